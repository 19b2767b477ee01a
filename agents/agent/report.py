"""Agent -> orchestrator/backend messages: live events and the end-of-mission report.

Keys ``vehicle/<vid>/events`` and ``vehicle/<vid>/report`` of
:mod:`agents.protocol.keys`. Encoded and decoded with
:func:`agents.protocol.messages.encode` / :func:`~agents.protocol.messages.decode`
like every other payload (JSON with ``type`` tag and schema version ``v``).
"""

from __future__ import annotations

import msgspec

from agents.protocol.messages import SCHEMA_VERSION


class AgentEvent(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True,
                 tag="agent_event", tag_field="type"):
    """Something an agent did or noticed (design, fault, teammate lost, command).

    Attributes:
        vehicle: the agent's vehicle.
        seq: per-vehicle event number.
        t_s: mission time [s].
        kind: event kind (``design``, ``design_failed``, ``mpc_fallback``,
            ``teammate_lost``, ``command``, ``checkpoints``, ...).
        detail: human-readable detail.
    """

    vehicle: str
    seq: int
    t_s: float
    kind: str
    detail: str = ""
    v: int = SCHEMA_VERSION


class AgentReport(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True,
                  tag="agent_report", tag_field="type"):
    """Summary an agent publishes when its mission ends.

    Attributes:
        vehicle: the agent's vehicle.
        t_s: mission time at the end [s].
        steps: control steps run.
        mpc_s: wall time of every MPC step [s].
        design_s: wall time of every design [s].
        estimate_s: wall time of every estimator update [s].
        step_s: wall time of every whole cascade step (incl. design) [s].
        step_cpu_s: CPU time of the agent's main thread in every step [s]
            (independent of how many processes share the cores).
        mpc_status: controller status -> count.
        events: event kind -> count.
        n_measurements: measurements held at the end (own and teammates').
        theta_hat: final estimate.
        done: finished by a stop command (else by the end of the mission).
    """

    vehicle: str
    t_s: float
    steps: int
    mpc_s: list[float]
    design_s: list[float]
    estimate_s: list[float]
    step_s: list[float]
    step_cpu_s: list[float]
    mpc_status: dict[str, int]
    events: dict[str, int]
    n_measurements: int
    theta_hat: tuple[float, float, float, float, float, float]
    done: bool = False
    v: int = SCHEMA_VERSION
