"""Decentralized mixed-integer MPC controller, thesis sec. 2.4.3 and 4.5.

One call of :meth:`MpcController.step` is one control cycle of one vehicle:

1. **Local subsystem** (sec. 2.4.3): the own vehicle plus the teammates within
   communication range, nearest first, at most ``max_subsystem`` vehicles in
   all (:func:`select_subsystem`). Kinds may differ: every vehicle enters the
   MILP through its :class:`~agents.control.dynamics.VehicleModel`.
2. **Model**: dynamics of every vehicle, checkpoint patrol (4.2)-(4.8),
   waypoint following (4.6), collision avoidance (hard 2.44-2.45 or soft
   2.40-2.41), optional control effort and any extra terms (e.g. target
   observation) passed as callables.
3. **Primal heuristic** (:mod:`agents.control.heuristic`): every vehicle's next
   checkpoint visit(s) chosen by evaluating J3 + J4 exactly, including the
   previous step's plan shifted by one step as a candidate (warm start);
   binaries fixed, the rest completed by one LP, and the result passed to
   HiGHS as a full MIP start. HiGHS improves it in the rest of the budget.
4. **Command**: only the own first move is returned, as the velocity state
   after the first step (sec. 4.4.1) and the first control input, with the
   predicted plan of every subsystem vehicle.

Failures never raise into the loop: an infeasible model, a timeout without an
incumbent or any error gives a safe command -- brake towards hover for a
double integrator, stop climbing and turning ("hold heading") for a fixed-wing
-- with ``status == "fallback"`` and ``reason`` saying why; warnings are
rate-limited.

The controller is pure numerics: no I/O; the only clock is the injected
``clock`` that measures compute time to share the time budget between
model building, heuristic and HiGHS.
"""

from __future__ import annotations

import dataclasses
import itertools
import logging
import math
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import highspy
import numpy as np
from numpy.typing import ArrayLike, NDArray

from agents.control import safety as _safety
from agents.control.distance import directions, lower_factor
from agents.control.dynamics import (
    DoubleIntegrator,
    DoubleIntegratorSpec,
    VehicleModel,
    VehicleVars,
)
from agents.control.fixed_wing import (
    add_encounter_separation,
    joint_maneuver,
    maneuver_penalty,
)
from agents.control.heuristic import (
    VisitPlan,
    brake_path,
    earliest_arrivals,
    guess_path,
    penalty_rollout,
    ranked_visit_plans,
    visit_options,
)
from agents.control.milp import Milp, MilpResult
from agents.control.problem import SubsystemProblem
from agents.control.safety import (
    add_floor,
    add_plane_contracts,
    contract_rows,
    plane_contracts,
)
from agents.control.terms.checkpoints import Checkpoints, CheckpointVars, add_checkpoints
from agents.control.terms.collision import (
    ROBUST_TERM,
    PairSeparation,
    add_collision_avoidance,
    add_first_step_robustness,
)
from agents.control.terms.effort import add_effort
from agents.control.terms.waypoints import add_waypoints

logger = logging.getLogger(__name__)

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
MpcStatus = Literal["optimal", "feasible", "fallback"]
ExtraTerm = Callable[[SubsystemProblem], Any]


# ---------------------------------------------------------------- settings
@dataclass(frozen=True)
class MpcSettings:
    """Options of the decentralized MPC (mirrors the scenario's ``mpc`` block, DESIGN 2.2).

    Attributes:
        dt_s: control interval Delta t [s].
        horizon: prediction horizon N [steps].
        n_d: hyperplanes per coordinate plane of the distance linearization.
        d_check_m: measurement range d_check [m]: a visit is within it.
        d_col_m: minimum separation d_col [m].
        q1, q2, q3, q4: weights of J1 (waypoints), J2 (checkpoint distances),
            J3 (unvisited penalties), J4 (maximum penalty), eq. (4.8).
        max_subsystem: most vehicles in one local subsystem, own included.
        time_limit_s: compute budget per control step [s] (model building,
            heuristic and HiGHS together).
        collision: ``"hard"`` (2.44-2.45), ``"soft"`` (2.40-2.41) or ``"off"``.
        collision_weight: q_delta of a soft collision violation (per pair-step).
        inter_sample: certify separation over whole segments between control
            instants, not only at the instants (see
            :func:`~agents.control.terms.collision.add_collision_avoidance`).
        collision_margin_m: extra separation [m] at predicted steps for plant
            noise and tracking error (e.g. :func:`noise_margin_m`).
        robust_first_step: make the own first move safe against anything the
            teammates can do within the step, and avoid collision courses at
            step 1 (soft, :func:`~agents.control.terms.collision.add_first_step_robustness`;
            needs ``inter_sample``).
        robust_weight: cost per metre of violating those conditions.
        robust_coast_teammate: the teammate in the coasting condition: its
            state as this plan predicts it (``"predicted"``) or the worst point
            of its reachable box, coasting on at its measured velocity
            (``"current"``, each vehicle leaves a collision course by itself).
        comm_range_m: communication range d_com [m] for the subsystem.
        delta_p: penalty increase per step Delta p (scaled by priority, 4.2).
        effort_weight: q_u of the L1 control effort (0: no term).
        visit_margin_m: Euclidean safety margin [m] inside d_check for planned
            visits (absorbs plant noise).
        conservative_visits: scale the visit radius by the linearization's
            worst-case factor so planned visits are Euclidean visits.
        heuristic: build the primal heuristic's MIP start.
        second_visits: let the heuristic plan two visits per vehicle.
        mip_rel_gap: relative gap at which HiGHS stops.
        min_solve_s: HiGHS gets at least this long even if building was slow [s].
        min_improve_s: with a heuristic start and less than this left of the
            budget, HiGHS is skipped and the start applied [s].
        min_search_s: without a MIP start, HiGHS runs only when at least this
            much of the budget is left [s] (on Table 4.1 its first incumbent
            comes after 110-210 ms, and stopped on a CPU clock its first limit
            check after 60-90 ms); else the previous plan or the fallback.
        reserve_s: part of the budget kept back for handing the model to HiGHS,
            its overshoot of the time limit and reading the solution [s]; the
            controller adds the largest of HiGHS' last 20 overruns (with and
            without a MIP start apart). The step is deadline-driven: the
            command applied if HiGHS gives nothing usable (previous plan or
            fallback) is computed before HiGHS, which gets what is left.
        lp_time_limit_s: limit of each of the heuristic's LPs [s] (they are
            small; the limit only guards against pathological cases).
        threads: HiGHS threads.
        domain_lb_m, domain_ub_m: optional domain box [m] for predicted positions.
        mip_work_checks: optional deterministic work limit of HiGHS: it is
            interrupted at its ``mip_work_checks``-th MIP limit check (see
            :meth:`~agents.control.milp.Milp.solve` ``work_limit_checks``;
            ``None``: none). With a constant budget clock (lockstep simulation)
            and a ``time_limit_s`` that never binds, a step's result does not
            depend on the machine's speed or load. About 50 ms per check on the
            Table 4.1 subsystem (2 checks ~ the 100 ms design budget).
        safety_filter: double integrators: a plan whose first move is not
            ``d_col + collision_margin`` clear of everything the teammates can
            reach within the step (:func:`first_step_clearance`) is replaced
            by the :func:`cooperative_fallback` (status ``fallback``); so is a
            plan (heuristic start or HiGHS') that pays more than
            ``robust_slack_tol_m`` of the first-step robustness slack
            (:func:`robustness_slack_m`).
        robust_slack_tol_m: largest first-step robustness slack [m] a plan may
            pay and still be applied when ``safety_filter`` is on.
        heuristic_candidates: how many of the best visit plans (by the
            heuristic's score, :func:`~agents.control.heuristic.ranked_visit_plans`)
            are completed by LPs; the one with the lowest true MILP objective
            is the MIP start.
        heuristic_share: further candidates are only completed while less
            than this fraction of ``time_limit_s`` is spent.
        neighbour_planes: every double integrator of the subsystem keeps
            its half-space of the separating plane with every *known* vehicle
            it is engaged with (closing, and coasting within ``d_col + margin
            + neighbour_radius_m`` over ``neighbour_engage_s``),
            see :mod:`agents.control.safety`; the safety filter then checks the
            first move against every known teammate, not only the subsystem.
        neighbour_engage_s: look-ahead [s] of the engagement test.
        neighbour_radius_m: extra distance [m] of the engagement test.
        neighbour_weight: cost per metre of a plane contract's margin part
            (the ``d_col / 2`` part is hard).
        floor_margin_m: predicted altitudes of double integrators stay this
            far above the domain floor (``domain_lb_m[2]``; column bounds,
            relaxed only where a full climb cannot reach it, see
            :func:`~agents.control.safety.add_floor`), for the plant's
            tracking error; ``None``: only the domain box.
    """

    dt_s: float = 1.0
    horizon: int = 10
    n_d: int = 8
    d_check_m: float = 5.0
    d_col_m: float = 2.0
    q1: float = 2.0
    q2: float = 1.0
    q3: float = 2000.0
    q4: float = 2000.0
    max_subsystem: int = 3
    time_limit_s: float = 0.5
    collision: Literal["hard", "soft", "off"] = "hard"
    collision_weight: float = 1.0e4
    inter_sample: bool = True
    collision_margin_m: float = 0.5
    robust_first_step: bool = True
    robust_weight: float = 1.0e4
    comm_range_m: float = 1000.0
    delta_p: float = 1.0
    effort_weight: float = 0.0
    visit_margin_m: float = 0.5
    conservative_visits: bool = True
    heuristic: bool = True
    second_visits: bool = True
    mip_rel_gap: float = 1e-3
    min_solve_s: float = 0.005
    min_improve_s: float = 0.015
    min_search_s: float = 0.05
    reserve_s: float = 0.012
    lp_time_limit_s: float = 0.05
    threads: int = 1
    domain_lb_m: tuple[float, float, float] | None = None
    domain_ub_m: tuple[float, float, float] | None = None
    mip_work_checks: int | None = None
    safety_filter: bool = True
    robust_slack_tol_m: float = 0.01
    heuristic_candidates: int = 1
    heuristic_share: float = 0.5
    robust_coast_teammate: Literal["predicted", "current"] = "predicted"
    neighbour_planes: bool = True
    neighbour_engage_s: float = 3.0
    neighbour_radius_m: float = 5.0
    neighbour_weight: float = 1.0e4
    floor_margin_m: float | None = 2.0

    def __post_init__(self) -> None:
        if not (self.dt_s > 0 and math.isfinite(self.dt_s)):
            raise ValueError(f"dt_s must be > 0, got {self.dt_s}")
        if self.horizon < 1:
            raise ValueError(f"horizon must be >= 1, got {self.horizon}")
        if self.max_subsystem < 1:
            raise ValueError(f"max_subsystem must be >= 1, got {self.max_subsystem}")
        if not self.time_limit_s >= 0:
            raise ValueError(f"time_limit_s must be >= 0, got {self.time_limit_s}")
        if self.mip_work_checks is not None and self.mip_work_checks < 1:
            raise ValueError(f"mip_work_checks must be >= 1 or None, got {self.mip_work_checks}")
        if self.collision not in ("hard", "soft", "off"):
            raise ValueError(f"collision must be hard/soft/off, got {self.collision!r}")
        if self.robust_coast_teammate not in ("predicted", "current"):
            raise ValueError("robust_coast_teammate must be predicted/current, got "
                             f"{self.robust_coast_teammate!r}")
        if self.heuristic_candidates < 1:
            raise ValueError(f"heuristic_candidates must be >= 1, got {self.heuristic_candidates}")
        if not 0.0 <= self.heuristic_share <= 1.0:
            raise ValueError(f"heuristic_share must be in [0, 1], got {self.heuristic_share}")
        if not self.robust_slack_tol_m >= 0:
            raise ValueError(f"robust_slack_tol_m must be >= 0, got {self.robust_slack_tol_m}")
        if not self.collision_margin_m >= 0:
            raise ValueError(f"collision_margin_m must be >= 0, got {self.collision_margin_m}")
        if not self.d_check_m > self.visit_margin_m >= 0:
            raise ValueError("need d_check_m > visit_margin_m >= 0")
        if not (self.neighbour_engage_s >= 0 and self.neighbour_radius_m >= 0):
            raise ValueError("neighbour_engage_s and neighbour_radius_m must be >= 0")
        if self.floor_margin_m is not None and not self.floor_margin_m >= 0:
            raise ValueError(f"floor_margin_m must be >= 0 or None, got {self.floor_margin_m}")
        for name in ("q1", "q2", "q3", "q4", "effort_weight", "collision_weight", "delta_p",
                     "neighbour_weight"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must be >= 0")

    @classmethod
    def from_scenario(cls, mpc: dict[str, Any], *, comm_range_m: float | None = None,
                      **overrides: Any) -> MpcSettings:
        """From the scenario document's ``mpc`` block (DESIGN 2.2 names).

        Args:
            mpc: ``{"dt", "horizon", "n_d", "d_check", "d_col", "weights":
                {"q1".."q4"}, "max_subsystem", "time_limit"}`` (all optional).
            comm_range_m: the scenario's ``comm.range``.
            overrides: further fields of this class.
        """
        w = mpc.get("weights", {}) or {}
        kw: dict[str, Any] = {}
        for src, dst in (("dt", "dt_s"), ("horizon", "horizon"), ("n_d", "n_d"),
                         ("d_check", "d_check_m"), ("d_col", "d_col_m"),
                         ("max_subsystem", "max_subsystem"), ("time_limit", "time_limit_s")):
            if src in mpc and mpc[src] is not None:
                kw[dst] = mpc[src]
        for q in ("q1", "q2", "q3", "q4"):
            if q in w and w[q] is not None:
                kw[q] = float(w[q])
        if comm_range_m is not None:
            kw["comm_range_m"] = float(comm_range_m)
        kw.update(overrides)
        return cls(**kw)


# ------------------------------------------------------------------- views
@dataclass(frozen=True)
class VehicleView:
    """What one vehicle knows about one vehicle of the team (itself included).

    Attributes:
        vehicle_id: identifier.
        model: its MILP model (double integrator, fixed-wing, ...).
        state: its last known state in the model's layout (e.g. ``(p, v)``
            [m, m/s] for a double integrator; ``(x, y, z, phi, vz, omega)`` for a
            fixed-wing).
        waypoint_m: its current designed waypoint [m], or ``None``.
    """

    vehicle_id: str
    model: VehicleModel
    state: FloatArray
    waypoint_m: FloatArray | None = None

    @property
    def position_m(self) -> FloatArray:
        """Position [m], the first ``dim`` state entries."""
        return np.asarray(self.state, dtype=float)[: self.model.dim]


def quadrotor(vehicle_id: str, position_m: ArrayLike, velocity_m_s: ArrayLike = (0, 0, 0), *,
              v_max_m_s: float = 8.0, u_max_m_s2: float = 3.0,
              discretization: Literal["exact", "euler"] = "exact",
              waypoint_m: ArrayLike | None = None) -> VehicleView:
    """Convenience :class:`VehicleView` of a 3-D double-integrator quadrotor."""
    model = DoubleIntegrator(DoubleIntegratorSpec(v_max_m_s=v_max_m_s, u_max_m_s2=u_max_m_s2,
                                                  dim=3), discretization=discretization)
    state = np.concatenate([np.asarray(position_m, float), np.asarray(velocity_m_s, float)])
    wp = None if waypoint_m is None else np.asarray(waypoint_m, dtype=float)
    return VehicleView(vehicle_id, model, state, wp)


def select_subsystem(own: VehicleView, teammates: Sequence[VehicleView], *,
                     comm_range_m: float, max_subsystem: int) -> list[VehicleView]:
    """The local subsystem of sec. 2.4.3: own vehicle first, then the teammates
    within ``comm_range_m`` (Euclidean), nearest first, at most ``max_subsystem``
    vehicles in all. Ties keep the input order."""
    p0 = own.position_m
    cand = []
    for n, tm in enumerate(teammates):
        if tm.vehicle_id == own.vehicle_id or tm.model.dim != own.model.dim:
            continue
        d = float(np.linalg.norm(tm.position_m - p0))
        if d <= comm_range_m:
            cand.append((d, n, tm))
    cand.sort(key=lambda t: (t[0], t[1]))
    return [own] + [tm for _, _, tm in cand[: max(max_subsystem - 1, 0)]]


# ----------------------------------------------------------------- command
@dataclass(frozen=True)
class MpcCommand:
    """Output of one control step for the own vehicle.

    Attributes:
        vehicle_id: the controlled vehicle.
        status: ``optimal`` (proved within the gap), ``feasible`` (best plan
            found within the budget) or ``fallback`` (safe command).
        reason: why a fallback or a non-optimal plan (empty when optimal).
        source: where the applied plan came from: ``mip`` (HiGHS improved or
            proved it), ``heuristic`` (the MIP start, unimproved), ``previous``
            (this step's solve gave nothing: the previous plan's next move) or
            ``safe`` (brake / hold heading).
        velocity: the velocity state after the first step (sec. 4.4.1): ``v^1``
            [m/s] for a double integrator, ``(vz, omega)`` [m/s, rad/s] for a
            fixed-wing.
        control: the first input ``u^0`` (accelerations).
        plan_m: own predicted positions [m], shape ``(N + 1, dim)``.
        team_plans_m: predicted positions of every subsystem vehicle, by id.
        subsystem: ids of the subsystem's vehicles, own first.
        visits: planned checkpoint visits of the own vehicle, ``(index, step)``
            with indices into the input checkpoints.
        build_time_s, solve_time_s, total_time_s: compute times [s].
        mip_gap: relative MIP gap at return (``inf`` if unknown).
        objective: objective of the applied plan (``nan`` for a fallback).
        rows, cols, binaries: MILP size.
    """

    vehicle_id: str
    status: MpcStatus
    reason: str
    source: Literal["mip", "heuristic", "previous", "safe"]
    velocity: FloatArray
    control: FloatArray
    plan_m: FloatArray
    team_plans_m: dict[str, FloatArray] = field(default_factory=dict)
    subsystem: tuple[str, ...] = ()
    visits: tuple[tuple[int, int], ...] = ()
    build_time_s: float = 0.0
    solve_time_s: float = 0.0
    total_time_s: float = 0.0
    mip_gap: float = math.inf
    objective: float = math.nan
    rows: int = 0
    cols: int = 0
    binaries: int = 0


def safe_command(model: VehicleModel, state: ArrayLike, *, dt_s: float,
                 horizon: int) -> tuple[FloatArray, FloatArray, FloatArray]:
    """A command that needs no optimization.

    Double integrator: brake towards hover (``u = clip(-v / dt, +-u_max)``);
    fixed-wing: stop climbing and turning (hold heading, constant speed);
    anything else: zero input.

    Returns:
        ``(velocity after one step, first control, predicted positions (N+1, dim))``.
    """
    x = np.asarray(state, dtype=float).ravel()
    dim = model.dim
    if isinstance(model, DoubleIntegrator):
        um = model.spec.u_max
        p, v = x[:dim].copy(), x[dim:2 * dim].copy()
        plan = np.empty((horizon + 1, dim))
        plan[0] = p
        first_v, first_u = None, None
        for k in range(horizon):
            u = np.clip(-v / dt_s, -um, um)
            p = p + dt_s * v + (0.5 * dt_s * dt_s * u if model.discretization == "exact" else 0.0)
            v = v + dt_s * u
            if first_u is None:
                first_u, first_v = u.copy(), v.copy()
            plan[k + 1] = p
        assert first_u is not None and first_v is not None  # horizon >= 1
        return first_v, first_u, plan
    spec = getattr(model, "spec", None)
    if getattr(model, "kind", "") == "fixed_wing" and spec is not None and x.size == 6:
        uz_max = float(getattr(spec, "uz_max_m_s2", 0.0))
        uw_max = float(getattr(spec, "uomega_max_rad_s2", 0.0))
        speed = float(getattr(spec, "speed_m_s", 0.0))
        px, py, pz, phi, vz, om = x
        plan = np.empty((horizon + 1, 3))
        plan[0] = (px, py, pz)
        first: tuple[FloatArray, FloatArray] | None = None
        for k in range(horizon):
            u = np.array([np.clip(-vz / dt_s, -uz_max, uz_max),
                          np.clip(-om / dt_s, -uw_max, uw_max)])
            px += dt_s * speed * math.cos(phi)
            py += dt_s * speed * math.sin(phi)
            pz += dt_s * vz
            phi += dt_s * om
            vz += dt_s * u[0]
            om += dt_s * u[1]
            if first is None:
                first = (np.array([vz, om]), u)
            plan[k + 1] = (px, py, pz)
        assert first is not None
        return first[0], first[1], plan
    n_u = 3
    return np.zeros(dim), np.zeros(n_u), np.repeat(x[None, :dim], horizon + 1, axis=0)


def _teammate_box(tm: VehicleView, t: FloatArray) -> tuple[FloatArray, FloatArray] | None:
    """Centre ``(T, dim)`` and half-width ``(T, dim)`` of the box a double-integrator
    teammate can reach ``t`` seconds from its current state (coasting plus
    ``u_max t^2 / 2`` per axis); ``None`` for other kinds."""
    if not isinstance(tm.model, DoubleIntegrator):
        return None
    dim = tm.model.dim
    x = np.asarray(tm.state, dtype=float)
    c = x[None, :dim] + t[:, None] * x[None, dim:2 * dim]
    hw = 0.5 * t[:, None] ** 2 * tm.model.spec.u_max[None, :]
    return c, hw


def robustness_slack_m(prob: SubsystemProblem, x: ArrayLike) -> float:
    """Largest first-step robustness slack [m] (box or coasting condition of
    :func:`~agents.control.terms.collision.add_first_step_robustness`) paid by
    the column vector ``x``; 0 when the problem has no such term."""
    rec = prob.terms.get(ROBUST_TERM)
    if rec is None or not rec.idx:
        return 0.0
    xv = np.asarray(x, dtype=float)
    cols = np.concatenate(rec.idx)
    return float(np.max(xv[cols], initial=0.0))


def first_step_clearance(model: VehicleModel, state: ArrayLike, control: ArrayLike,
                         teammates: Sequence[VehicleView], *, dt_s: float,
                         samples: int = 11) -> float:
    """Smallest Euclidean distance [m], over ``t`` in ``[0, dt]``, between the own
    double integrator applying ``control`` and every point a double-integrator
    teammate can reach from its current state within ``t`` -- whatever that
    teammate decides. ``inf`` if there is nothing to check (other kinds)."""
    if not isinstance(model, DoubleIntegrator) or not teammates:
        return math.inf
    dim = model.dim
    x = np.asarray(state, dtype=float)
    u = np.clip(np.asarray(control, dtype=float), -model.spec.u_max, model.spec.u_max)
    t = np.linspace(0.0, dt_s, samples)
    p = x[None, :dim] + t[:, None] * x[None, dim:2 * dim] + 0.5 * t[:, None] ** 2 * u[None]
    best = math.inf
    for tm in teammates:
        box = _teammate_box(tm, t)
        if box is None or tm.model.dim != dim:
            continue
        c, hw = box
        gap = np.maximum(np.abs(p - c) - hw, 0.0)
        best = min(best, float(np.sqrt(np.sum(gap * gap, axis=1)).min()))
    return best


def evasive_control(model: DoubleIntegrator, state: ArrayLike,
                    teammates: Sequence[VehicleView], *, dt_s: float
                    ) -> tuple[FloatArray, float]:
    """The input among braking and full acceleration along every axis
    combination (26 in 3D) with the largest :func:`first_step_clearance`.

    Returns:
        ``(control, clearance [m])``.
    """
    dim = model.dim
    x = np.asarray(state, dtype=float)
    um = model.spec.u_max
    cands = [np.clip(-x[dim:2 * dim] / dt_s, -um, um)]
    for sgn in itertools.product((-1.0, 0.0, 1.0), repeat=dim):
        if any(sgn):
            cands.append(np.asarray(sgn) * um)
    scores = [first_step_clearance(model, x, u, teammates, dt_s=dt_s) for u in cands]
    n = int(np.argmax(scores))
    return cands[n], float(scores[n])


def _coast_plan(model: DoubleIntegrator, state: ArrayLike, u0: FloatArray, *, dt_s: float,
                horizon: int) -> tuple[FloatArray, FloatArray, FloatArray]:
    """``(v^1, u^0, positions)`` for ``u0`` first, then braking to hover."""
    dim = model.dim
    x = np.asarray(state, dtype=float)
    a, b = model.matrices(dt_s)
    x1 = a @ x + b @ u0
    v1 = np.clip(x1[dim:], -model.spec.v_max, model.spec.v_max)
    x1 = np.concatenate([x1[:dim], v1])
    _, _, rest = safe_command(model, x1, dt_s=dt_s, horizon=max(horizon - 1, 1))
    plan = np.concatenate([x[None, :dim], rest[: horizon]], axis=0)
    return v1, u0, plan


# ---------------------------------------------------- cooperative fallback
def _braking_samples(model: DoubleIntegrator, state: ArrayLike, *, dt_s: float, horizon: int,
                     samples: int) -> FloatArray:
    """Positions ``(horizon * samples + 1, dim)`` of the continuous braking
    manoeuvre of :func:`safe_command` (``u = clip(-v / dt, +-u_max)`` held over
    each step), sampled ``samples`` times per step."""
    dim = model.dim
    x = np.asarray(state, dtype=float)
    p, v = x[:dim].copy(), x[dim:2 * dim].copy()
    um = model.spec.u_max
    tau = np.linspace(0.0, dt_s, samples + 1)[1:]
    out = [p.copy()]
    for _ in range(horizon):
        u = np.clip(-v / dt_s, -um, um)
        out.extend(p[None] + tau[:, None] * v[None] + 0.5 * tau[:, None] ** 2 * u[None])
        p = p + dt_s * v + 0.5 * dt_s * dt_s * u
        v = v + dt_s * u
    return np.asarray(out)


def separating_plane(first: VehicleView, second: VehicleView, *, dt_s: float, horizon: int,
                     n_d: int, samples: int = 4) -> tuple[FloatArray, float, float]:
    """A plane that splits the space between two double-integrator vehicles,
    computed the same way by both (the pair is ordered by ``vehicle_id``).

    Candidates: the unit directions of the distance linearization and the
    current difference direction. The chosen unit normal ``g`` maximizes the
    gap ``min g . p_lo(t) - max g . p_hi(t)`` between both vehicles' braking
    manoeuvres over the horizon (``lo`` the smaller id); the plane lies
    midway, at ``g . p = s``. Both vehicles see the same two states, so they
    pick the same plane: whatever each then does inside its own half-space,
    the pair is separated by ``g . (p_lo - p_hi)``.

    Returns:
        ``(g, s, gap)`` with ``g`` pointing from ``hi`` to ``lo``; ``gap`` [m]
        is the braking manoeuvres' separation along ``g``.
    """
    lo, hi = sorted((first, second), key=lambda v: v.vehicle_id)
    assert isinstance(lo.model, DoubleIntegrator) and isinstance(hi.model, DoubleIntegrator)
    b_lo = _braking_samples(lo.model, lo.state, dt_s=dt_s, horizon=horizon, samples=samples)
    b_hi = _braking_samples(hi.model, hi.state, dt_s=dt_s, horizon=horizon, samples=samples)
    cand = [np.asarray(directions(lo.model.dim, n_d), dtype=float)]
    diff = lo.position_m - hi.position_m
    nrm = float(np.linalg.norm(diff))
    if nrm > 1e-9:
        cand.append((diff / nrm)[None])
    g_all = np.concatenate(cand, axis=0)
    proj_lo = b_lo @ g_all.T  # (M, G)
    proj_hi = b_hi @ g_all.T
    gaps = proj_lo.min(axis=0) - proj_hi.max(axis=0)
    n = int(np.argmax(gaps))
    s = 0.5 * (float(proj_lo[:, n].min()) + float(proj_hi[:, n].max()))
    return g_all[n].copy(), s, float(gaps[n])


def cooperative_fallback(own: VehicleView, teammates: Sequence[VehicleView], *, dt_s: float,
                         horizon: int, n_d: int, d_col_m: float, margin_m: float,
                         samples: int = 4, violation_weight: float = 1.0e4,
                         domain: tuple[tuple[float, float, float] | None,
                                       tuple[float, float, float] | None] = (None, None),
                         time_limit_s: float = 0.05, threads: int = 1,
                         ) -> tuple[FloatArray, FloatArray, FloatArray, float] | None:
    """A safe command consistent between vehicles that both need one.

    For every double-integrator teammate that could come within ``d_col_m``
    of the own vehicle over the horizon, both vehicles compute the same
    :func:`separating_plane`; the own vehicle then plans (one LP) to stay in
    its half-space, ``d_col / 2 + margin / 2`` from the plane, at ``samples``
    points of every step of the continuous double-integrator motion (plus the
    bound on the curvature between samples), tracking its braking manoeuvre.
    The rows are soft (cost ``violation_weight`` per metre inside
    ``d_col / 2``, a hundredth of it inside the margin), so the LP is always
    feasible; when the braking manoeuvres are separated by ``d_col + margin``
    along the plane, braking itself is the optimum. Two vehicles that both fall
    back at the same step therefore keep ``d_col`` apart whatever the other does
    inside its own half-space -- unlike independent evasive moves, which can
    choose the same side.

    Returns:
        ``(velocity after one step, first control, positions (N+1, dim),
        worst planned clearance [m])`` or ``None`` (other kinds, LP failure).
    """
    model = own.model
    if not isinstance(model, DoubleIntegrator):
        return None
    dim = model.dim
    vm = float(np.max(model.spec.v_max))
    planes: list[tuple[FloatArray, float]] = []
    for tm in teammates:
        if (tm.vehicle_id == own.vehicle_id or not isinstance(tm.model, DoubleIntegrator)
                or tm.model.dim != dim):
            continue
        reach = (vm + float(np.max(tm.model.spec.v_max))) * dt_s * horizon + d_col_m + margin_m
        if float(np.linalg.norm(tm.position_m - own.position_m)) > reach:
            continue
        g, s, _ = separating_plane(own, tm, dt_s=dt_s, horizon=horizon, n_d=n_d,
                                   samples=samples)
        if own.vehicle_id > tm.vehicle_id:  # own is "hi": keep g . p <= s - ...
            g, s = -g, -s
        planes.append((g, s))
    x0 = np.asarray(own.state, dtype=float)
    ref = _braking_samples(model, x0, dt_s=dt_s, horizon=horizon, samples=1)
    m = Milp()
    dlb, dub = domain
    vv = model.add_to(m, horizon=horizon, dt_s=dt_s, x0=x0,
                      pos_lb=None if dlb is None else np.asarray(dlb),
                      pos_ub=None if dub is None else np.asarray(dub))
    assert vv.vel is not None
    m.add_abs(vv.pos[1:].reshape(-1, 1), 1.0, const=-ref[1:].ravel(), weight=1.0)
    tau = np.linspace(0.0, dt_s, samples + 1)[1:]
    # between samples the motion is a parabola with curvature |g . u| <= |u|
    sag = float(np.linalg.norm(model.spec.u_max)) * (dt_s / samples) ** 2 / 8.0
    for g, s in planes:
        need = s + 0.5 * d_col_m + sag
        e1 = m.add_vars((horizon, samples), lb=0.0, cost=violation_weight)
        e2 = m.add_vars((horizon, samples), lb=0.0, ub=0.5 * margin_m,
                        cost=violation_weight / 100.0)
        for k in range(horizon):
            for j, t in enumerate(tau):
                # g . (p_k + t v_k + t^2/2 u_k) + e1 + e2 >= need + margin / 2
                idx = np.concatenate([vv.pos[k], vv.vel[k], vv.ctrl[k],
                                      [e1[k, j], e2[k, j]]])
                cof = np.concatenate([g, t * g, 0.5 * t * t * g, [1.0, 1.0]])
                m.add_row(idx, cof, lb=need + 0.5 * margin_m)
    res = m.solve(time_limit_s=time_limit_s, threads=threads)
    if res.status != "optimal" or res.x is None:
        logger.debug("cooperative fallback LP: %s (%s)", res.status, res.message)
        return None
    x = res.x
    u0 = np.clip(x[vv.ctrl[0]], -model.spec.u_max, model.spec.u_max)
    # planned clearance: the own distance to every plane, doubled
    worst = math.inf
    pos, vel, ctrl = x[vv.pos], x[vv.vel], x[vv.ctrl]
    for g, s in planes:
        for k in range(horizon):
            pk = (pos[k][None] + tau[:, None] * vel[k][None]
                  + 0.5 * tau[:, None] ** 2 * ctrl[k][None])
            worst = min(worst, 2.0 * (float((pk @ g).min()) - s - sag))
    return x[vv.vel[1]].copy(), u0, pos.copy(), worst


def maneuver_fallback(own: VehicleView, team: Sequence[VehicleView], *, dt_s: float,
                      horizon: int, max_combinations: int = 729, d_col_m: float | None = None,
                      margin_m: float = 0.0,
                      domain: tuple[tuple[float, float, float] | None,
                                    tuple[float, float, float] | None] = (None, None),
                      ) -> tuple[FloatArray, FloatArray, FloatArray, float] | None:
    """Best-effort safe command of a fixed-wing (alone or among teammates),
    consistent between the vehicles that need one: see
    :func:`agents.control.fixed_wing.joint_maneuver` (ground, separation and
    domain first, then the largest separation). Used when the MILP has no
    plan."""
    return joint_maneuver(own, team, dt_s=dt_s, horizon=horizon, d_col_m=d_col_m,
                          margin_m=margin_m, domain=domain, max_combinations=max_combinations)


def solve_fixed_lp(milp: Milp, cols: IntArray, vals: FloatArray, *, integer_cols: IntArray,
                   time_limit_s: float, threads: int = 1) -> FloatArray | None:
    """Solve the LP left when the integer columns ``cols`` are fixed to ``vals``.

    The model is handed to HiGHS with those columns fixed and *continuous*, so
    HiGHS runs its LP solver (dual simplex, ~5 ms here) instead of the MIP
    machinery (presolve, probing, ~50-90 ms for the same problem). The
    :class:`Milp` itself is left unchanged.

    Returns:
        The full column vector (integers rounded) or ``None`` if the LP is not
        solved to optimality.
    """
    try:
        h = milp.to_highs()
        nc = milp.num_cols
        h.changeColsBounds(int(cols.size), cols.astype(np.int32), vals, vals)
        if integer_cols.size:
            h.changeColsIntegrality(int(integer_cols.size), integer_cols.astype(np.int32),
                                    np.zeros(integer_cols.size, dtype=np.uint8))
        h.setOptionValue("time_limit", float(max(time_limit_s, 0.0)))
        h.setOptionValue("threads", int(threads))
        h.setOptionValue("solver", "simplex")
        h.run()
        if h.getModelStatus() != highspy.HighsModelStatus.kOptimal:
            return None
        x = np.asarray(h.getSolution().col_value, dtype=float)[:nc]
    except Exception as exc:  # noqa: BLE001 - the heuristic is optional
        logger.debug("fixed-binary LP failed: %s", exc)
        return None
    if integer_cols.size:
        x[integer_cols] = np.round(x[integer_cols])
    return x


class _RateLimitedLog:
    """Log the first occurrence of each kind of failure, then every ``every``-th."""

    def __init__(self, every: int = 50) -> None:
        self.every = every
        self.counts: dict[str, int] = {}

    def warn(self, key: str, msg: str, *args: object) -> None:
        n = self.counts.get(key, 0) + 1
        self.counts[key] = n
        if n == 1 or n % self.every == 0:
            logger.warning(msg + " (occurrence %d)", *args, n)


# --------------------------------------------------------------- controller
_WALL_GUARD = 20.0
"""Wall-clock guard of HiGHS runs, as a multiple of the budget, when the
controller stops HiGHS on its own (CPU) clock."""

@dataclass
class _Previous:
    """The last applied plan, for the shifted warm start."""

    ids: tuple[str, ...]
    cp_active: IntArray
    visits: dict[str, list[tuple[int, int]]]  # vehicle id -> [(input cp index, step)]
    controls: FloatArray | None = None  # own inputs (N, n_u) of the applied plan
    velocities: FloatArray | None = None  # own velocities (N + 1, dim)
    plan_m: FloatArray | None = None  # own positions (N + 1, dim)
    age: int = 0  # steps since the plan was computed


class MpcController:
    """The decentralized MPC of one vehicle (keeps the previous plan for warm starts).

    Args:
        settings: the options.
        clock: monotonic clock [s] for the compute budget (injected for tests).
        solver_on_clock: HiGHS' MIP runs stop on ``clock`` (polled at its MIP
            limit checks) rather than on their own wall-clock limit, which
            becomes a guard ``_WALL_GUARD`` times longer, as do the LP limits.
            For a CPU-time ``clock`` (``time.process_time``) on a machine
            shared with other jobs: the budget then means the compute a
            dedicated core would spend, whatever the load.
    """

    def __init__(self, settings: MpcSettings, *,
                 clock: Callable[[], float] = time.perf_counter,
                 solver_on_clock: bool = False) -> None:
        self.settings = settings
        self._clock = clock
        self._solver_on_clock = bool(solver_on_clock)
        self._lp_limit_s = settings.lp_time_limit_s * (_WALL_GUARD if solver_on_clock else 1.0)
        # warm the caches of the geometry (scipy half-space intersection) now,
        # not inside the first control step's time budget
        lower_factor(3, settings.n_d)
        lower_factor(2, settings.n_d)
        self._prev: _Previous | None = None
        self._log = _RateLimitedLog()
        # HiGHS time past its limit [s], with and without a MIP start
        self._overrun: dict[str, deque[float]] = {"start": deque(maxlen=20),
                                                  "nostart": deque(maxlen=20)}
        self._alt_cost: deque[float] = deque(maxlen=20)  # fallback command cost [s]
        self._repair_cost: deque[float] = deque(maxlen=20)  # start repair LP cost [s]
        self._probed = False  # this step's contract feasibility LP ran
        self._contracts_hard = True  # the contracts' d_col / 2 part is hard
        self._infeasible_hint = False  # this step's MILP shown infeasible by an LP
        # the neighbour-plane contracts of the model being built (for the heuristic)
        self._contracts: list[tuple[int, FloatArray, float]] = []

    def reset(self) -> None:
        """Forget the previous plan."""
        self._prev = None

    # ------------------------------------------------------------------ step
    def step(
        self,
        own: VehicleView,
        teammates: Sequence[VehicleView] = (),
        checkpoints: Checkpoints | None = None,
        *,
        extra_terms: Sequence[ExtraTerm] = (),
    ) -> MpcCommand:
        """One control step; never raises for solver or model failures.

        Args:
            own: the controlled vehicle.
            teammates: last known states (and waypoints) of the other vehicles.
            checkpoints: checkpoints and penalties as this vehicle knows them.
            extra_terms: callables ``f(problem)`` adding further terms (e.g.
                target observation) after the built-in ones.

        Returns:
            The :class:`MpcCommand`.
        """
        st = self.settings
        t0 = self._clock()
        w0 = time.perf_counter()
        self._infeasible_hint = self._probed = False
        team = select_subsystem(own, teammates, comm_range_m=st.comm_range_m,
                                max_subsystem=st.max_subsystem)
        ids = tuple(v.vehicle_id for v in team)
        # the safety checks see every known teammate, not only the subsystem
        known = _known_mates(own, team, teammates) if st.neighbour_planes else list(team[1:])
        try:
            prob, cpv, sep = self._build(team, checkpoints, extra_terms, everyone=teammates)
        except Exception as exc:  # noqa: BLE001 - nothing may raise into the loop
            self._log.warn("build", "MPC model build failed for %s: %s", own.vehicle_id, exc)
            return self._fallback(own, ids, f"build error: {exc}", t0, t0, team=team,
                                  everyone=teammates)
        t_build = self._clock()
        start: FloatArray | None = None
        start_visits: dict[str, list[tuple[int, int]]] = {}
        try:
            if st.heuristic and cpv is not None:
                start, start_visits = self._heuristic_start(prob, team, checkpoints, cpv, sep,
                                                            t0)
            elif st.heuristic:
                # no checkpoints: straight to the waypoints (or hover), separated
                is_di = np.array([isinstance(m, DoubleIntegrator) for m in prob.models])
                start, _ = self._separate_start(prob, team, None, sep,
                                                tuple(() for _ in team), np.empty(0),
                                                np.empty((0, prob.dim)), is_di)
            if (start is None and st.heuristic
                    and not all(isinstance(m, DoubleIntegrator) for m in prob.models)):
                # fixed-wings: simulated manoeuvres (hold heading, climb, turn)
                start = self._maneuver_start(prob, team, cpv, sep)
                start_visits = {}
            if (start is not None and st.safety_filter
                    and robustness_slack_m(prob, start) > st.robust_slack_tol_m
                    and self._clock() - t0 + st.reserve_s + _p90(self._alt_cost)
                    + _p90(self._repair_cost, 0.3 * st.time_limit_s) <= st.time_limit_s):
                # (without the time for the repair LP and the fallback after it,
                # the start is rejected below and the fallback applied)
                c0 = self._clock()
                start = self._repair_start(prob, start, t0)
                self._repair_cost.append(self._clock() - c0)
        except Exception as exc:  # noqa: BLE001
            self._log.warn("heuristic", "MPC heuristic failed for %s: %s", own.vehicle_id, exc)
            start = None
        # -- deadline-driven from here: whatever is applied if HiGHS gives
        # nothing usable is computed *before* HiGHS, which gets only what is
        # left of the budget (less its measured overrun) -- so the step ends
        # within the budget whichever path it takes
        deadline = t0 + st.time_limit_s
        start_issue = None if start is None else self._plan_issue(prob, start, own, team, known)
        if start is not None and start_issue is not None:
            self._log.warn("start_rejected", "MPC for %s: heuristic start rejected (%s)",
                           own.vehicle_id, start_issue)
        alt: MpcCommand | None = None
        if start is None:
            # the previous plan's next move, else the separating planes
            alt = self._shifted_plan(own, ids, "", t0, t_build, prob, team=[own, *known])
        if alt is None and (start is None or start_issue is not None):
            alt = self._timed_fallback(own, ids, t0, t_build, prob, team, teammates)
        kind = "start" if start is not None else "nostart"
        t_solve = self._clock()
        # (the largest recent overrun: a single late limit check costs the budget)
        remaining = deadline - st.reserve_s - max(self._overrun[kind], default=0.0) - t_solve
        if self._infeasible_hint:
            # the trajectory LP without visits cannot keep the hard rows the
            # MILP shares with it (neighbour-plane contracts): HiGHS could only
            # prove the MILP infeasible
            res = MilpResult("infeasible", None, math.nan, math.inf, 0.0, 0,
                             "plane contracts cannot be kept (trajectory LP infeasible)")
        elif start is not None and remaining < st.min_improve_s:
            # too little time left for HiGHS to improve the start (handing over
            # the model and presolve alone take ~5-10 ms): apply the start
            res = MilpResult("feasible", start, float(prob.milp.objective_value(start)),
                             math.inf, 0.0, 0, "no time left to improve the heuristic start")
        elif start is None and remaining < max(st.min_solve_s, st.min_search_s):
            # no MIP start and no time: HiGHS' first incumbent (and, stopped on a
            # CPU clock, its first limit check) comes after ~90 ms on Table 4.1
            res = MilpResult("no_solution", None, math.nan, math.inf, 0.0, 0,
                             "no MIP start and no time left for HiGHS")
        else:
            limit = max(remaining, 0.0)
            stop = None
            wall_limit = limit
            if self._solver_on_clock:
                # HiGHS' own limit is wall-clock: stop it on the budget clock
                # instead, with the wall limit only as a guard
                hard_stop = t_solve + limit
                clock = self._clock

                def stop() -> bool:
                    return clock() >= hard_stop

                # HiGHS checks its own (wall) limit more often than it calls
                # the interrupt (the first call comes after presolve and the
                # root LP, ~60-90 ms on the 4-vehicle subsystem): the limit
                # scaled by this step's wall / budget-clock ratio stops it
                # near the budget on a loaded machine too
                ratio = (time.perf_counter() - w0) / max(t_solve - t0, 1e-6)
                wall_limit = limit * min(max(1.25 * ratio, 1.0), _WALL_GUARD)
            res = prob.solve(time_limit_s=wall_limit, mip_rel_gap=st.mip_rel_gap,
                             mip_start=start, threads=st.threads,
                             work_limit_checks=st.mip_work_checks, interrupt=stop)
            if res.status != "optimal":
                self._overrun[kind].append(self._clock() - t_solve - limit)
        t_end = self._clock()
        x: FloatArray | None = res.x if res.ok else None
        source: Literal["mip", "heuristic", "previous", "safe"] = "mip"
        reason: str = "" if res.status == "optimal" else res.status
        why = f"{res.status}: {res.message}"
        rejected = False  # a plan was there but the safety filter rejected it
        if (x is not None and start is not None and res.status != "optimal"
                and abs(res.objective - prob.milp.objective_value(start))
                <= 1e-7 * max(1.0, abs(res.objective))):
            x, source = start, "heuristic"
        if x is not None:
            issue = start_issue if source == "heuristic" else self._plan_issue(
                prob, x, own, team, known)
            if issue is not None:
                why, rejected = issue, True
                if source == "mip" and start is not None and start_issue is None:
                    # HiGHS' plan is rejected, the start it improved is not
                    x, source = start, "heuristic"
                    reason = f"HiGHS plan rejected ({issue}); heuristic plan"
                else:
                    x = None
        elif start is not None and start_issue is None:
            # HiGHS ended without an incumbent (e.g. rejected the start): the
            # LP-completed heuristic plan is itself feasible, use it.
            x, source, reason = start, "heuristic", f"solver {res.status}; heuristic plan"
        elif start is not None:
            why, rejected = start_issue or why, True
        if x is None:
            if alt is None or (rejected and alt.source == "previous"):
                # a rejected plan goes to the separating planes, not the old plan
                alt = self._timed_fallback(own, ids, t0, t_build, prob, team, teammates)
            return self._finish_alt(own, alt, why, t0,
                                    key="filter" if rejected else res.status)
        return self._command(own, team, prob, cpv, x, res, source, reason, t0, t_build, t_end,
                             start_visits if source == "heuristic" else None)

    def _plan_issue(self, prob: SubsystemProblem, x: FloatArray, own: VehicleView,
                    team: Sequence[VehicleView], known: Sequence[VehicleView]) -> str | None:
        """Why the safety filter rejects the plan ``x`` (``None``: it does not).

        A plan that pays the first-step robustness slack is not safe against
        every teammate behaviour over the step, or leaves the pair on a
        collision course at the next instant (seen in the 4-vehicle patrol: a
        heuristic start applied unimproved, 7 m apart and closing at ~15 m/s,
        then 0.5 m). The first move must also be clear of everything the known
        teammates can reach within the step, whatever their own plans (the
        separating planes instead, which every vehicle in this situation
        computes alike; a pair where one is clear is safe anyway).
        """
        st = self.settings
        if not st.safety_filter or st.collision == "off":
            return None
        if len(team) > 1:
            paid = robustness_slack_m(prob, x)
            if paid > st.robust_slack_tol_m:
                return f"plan pays {paid:.2f} m robustness slack"
        if known and isinstance(own.model, DoubleIntegrator):
            u0 = x[prob.vehicles[0].ctrl[0]]
            clear = first_step_clearance(own.model, own.state, u0, known, dt_s=st.dt_s)
            if clear < st.d_col_m + st.collision_margin_m:
                return f"first move {clear:.2f} m clear"
        return None

    def _timed_fallback(self, own: VehicleView, ids: tuple[str, ...], t0: float,
                        t_build: float, prob: SubsystemProblem, team: Sequence[VehicleView],
                        everyone: Sequence[VehicleView]) -> MpcCommand:
        """:meth:`_fallback` (reason left to the caller), its cost recorded for
        the heuristic's deadline."""
        c0 = self._clock()
        cmd = self._fallback(own, ids, "", t0, t_build, prob=prob, team=team, everyone=everyone)
        self._alt_cost.append(self._clock() - c0)
        return cmd

    def _finish_alt(self, own: VehicleView, alt: MpcCommand, why: str, t0: float, *,
                    key: str) -> MpcCommand:
        """The precomputed alternative command with the step's reason and times
        (``key``: rate-limited warning kind)."""
        t_end = self._clock()
        if alt.source == "previous":
            self._log.warn("shifted", "MPC for %s: %s; applying the previous plan",
                           own.vehicle_id, why)
        else:
            self._prev = None
            self._log.warn(key, "MPC for %s: %s%s", own.vehicle_id, why,
                           alt.reason or "; braking")
        return dataclasses.replace(alt, reason=f"{why}{alt.reason}",
                                   solve_time_s=t_end - t0 - alt.build_time_s,
                                   total_time_s=t_end - t0)

    # ----------------------------------------------------------------- build
    def _build(self, team: Sequence[VehicleView], checkpoints: Checkpoints | None,
               extra_terms: Sequence[ExtraTerm], *, everyone: Sequence[VehicleView] = ()
               ) -> tuple[SubsystemProblem, CheckpointVars | None, PairSeparation | None]:
        st = self.settings
        prob = SubsystemProblem.build(
            [v.model for v in team], [np.asarray(v.state, float) for v in team],
            horizon=st.horizon, dt_s=st.dt_s, n_d=st.n_d,
            pos_lb=None if st.domain_lb_m is None else np.asarray(st.domain_lb_m),
            pos_ub=None if st.domain_ub_m is None else np.asarray(st.domain_ub_m))
        cpv = None
        if checkpoints is not None and checkpoints.count:
            cpv = add_checkpoints(prob, checkpoints, d_check_m=st.d_check_m, delta_p=st.delta_p,
                                  q2=st.q2, q3=st.q3, q4=st.q4, margin_m=st.visit_margin_m,
                                  conservative=st.conservative_visits)
        wps = [v.waypoint_m for v in team]
        if st.q1 > 0 and any(w is not None for w in wps):
            add_waypoints(prob, wps, weight=st.q1)
        sep = None
        if st.collision != "off" and len(team) > 1:
            sep = add_collision_avoidance(prob, d_col_m=st.d_col_m, mode=st.collision,
                                          weight=st.collision_weight,
                                          inter_sample=st.inter_sample,
                                          margin_m=st.collision_margin_m)
            if st.inter_sample and st.robust_first_step:
                add_first_step_robustness(prob, sep, d_col_m=st.d_col_m,
                                          margin_m=st.collision_margin_m,
                                          weight=st.robust_weight,
                                          coast_teammate=st.robust_coast_teammate)
            add_encounter_separation(prob, d_col_m=st.d_col_m, margin_m=st.collision_margin_m)
        self._contracts = []
        if st.neighbour_planes and st.collision != "off":
            contracts = plane_contracts(
                team, everyone, dt_s=st.dt_s, horizon=st.horizon, n_d=st.n_d,
                d_col_m=st.d_col_m, margin_m=st.collision_margin_m,
                engage_s=st.neighbour_engage_s, radius_m=st.neighbour_radius_m)
            add_plane_contracts(prob, contracts, d_col_m=st.d_col_m,
                                margin_m=st.collision_margin_m, weight=st.neighbour_weight)
            self._contracts = list(contracts)
            # read when the rows are added (the module switch may change)
            self._contracts_hard = bool(_safety.HARD_CONTRACTS)
        if st.floor_margin_m is not None and st.domain_lb_m is not None:
            add_floor(prob, float(st.domain_lb_m[-1]) + st.floor_margin_m)
        if st.effort_weight > 0:
            add_effort(prob, weight=st.effort_weight)
        for term in extra_terms:
            term(prob)
        return prob, cpv, sep

    # ------------------------------------------------------------- heuristic
    def _heuristic_start(self, prob: SubsystemProblem, team: Sequence[VehicleView],
                         checkpoints: Checkpoints | None, cpv: CheckpointVars,
                         sep: PairSeparation | None, t0: float
                         ) -> tuple[FloatArray | None, dict[str, list[tuple[int, int]]]]:
        """Visit schedule -> fixed binaries -> LP -> full MIP start (or ``None``)."""
        assert checkpoints is not None
        st = self.settings
        milp = prob.milp
        n = prob.horizon
        cp_pos = checkpoints.positions_m[cpv.active]
        p0 = checkpoints.penalties[cpv.active]
        n_v, n_c = len(team), cp_pos.shape[0]
        # reachable boxes are the position bounds of double integrators; other
        # kinds get no heuristic visit (their binaries stay 0)
        lo, hi = milp.bounds(np.stack([v.pos for v in prob.vehicles]))
        is_di = np.array([isinstance(m, DoubleIntegrator) for m in prob.models])
        arrival = earliest_arrivals(lo, hi, cp_pos, cpv.radius_m)
        arrival[~is_di] = np.iinfo(np.int64).max // 4
        # visits at the current instant are the plant's (terms/checkpoints.py fixes b^0)
        arrival[cpv.now & is_di[:, None]] = 0
        # a visit at step k needs b[v, c, k] to be allowed by the model's bounds
        speed = np.array([float(np.min(m.spec.v_max)) if isinstance(m, DoubleIntegrator)
                          else 1.0 for m in prob.models]) * 0.8
        options = visit_options(arrival, cp_pos, horizon=n, second=st.second_visits,
                                speed_m_s=speed, dt_s=st.dt_s)
        warm = self._shifted_visits(team, cpv)
        for v, seq in enumerate(warm):
            # the previous plan's visits of a teammate are the plan this vehicle
            # made for it, not the one it flies: keep only those still inside
            # the reachable boxes (measured on the 10-vehicle patrol: most of
            # the infeasible trajectory LPs, 58 % of the steps, were these)
            if (seq and is_di[v] and seq not in options[v]
                    and _in_reach(lo[v], hi[v], cp_pos, cpv.radius_m, seq)):
                options[v].append(seq)
        # separable estimate of J2 along a guessed path
        sep_cost: list[dict[tuple[tuple[int, int], ...], float]] = []
        paths: list[dict[tuple[tuple[int, int], ...], FloatArray]] = []
        for v, veh in enumerate(team):
            costs: dict[tuple[tuple[int, int], ...], float] = {}
            pth: dict[tuple[tuple[int, int], ...], FloatArray] = {}
            x0 = np.asarray(veh.state, float)
            dim = prob.dim
            if is_di[v]:
                model = prob.models[v]
                assert isinstance(model, DoubleIntegrator)
                brake = brake_path(x0[:dim], x0[dim:2 * dim], horizon=n, dt_s=st.dt_s,
                                   u_max_m_s2=float(np.min(model.spec.u_max)))
            else:
                brake = np.repeat(x0[None, :dim], n + 1, axis=0)
            wp = veh.waypoint_m if st.q1 > 0 else None
            for seq in options[v]:
                path = guess_path(brake, seq, cp_pos)
                pth[seq] = path
                dsum = np.linalg.norm(path[:, None, :] - cp_pos[None], axis=-1).sum()
                costs[seq] = st.q2 / n_c * float(dsum)
                if wp is not None:
                    # J1 (4.6) along the same path: a visit plan is also paid for
                    # the detour from the vehicle's waypoint
                    costs[seq] += st.q1 * float(np.linalg.norm(
                        path - np.asarray(wp, float)[None, :dim], axis=-1).sum())
            sep_cost.append(costs)
            paths.append(pth)
        # enumerate in a canonical vehicle order (by id) so that every vehicle of
        # the team, solving the same subsystem with itself first, breaks ties
        # the same way and their plans agree
        perm = sorted(range(n_v), key=lambda v: team[v].vehicle_id)
        ranked = ranked_visit_plans(arrival[perm], p0, cpv.growth, horizon=n, q3=st.q3,
                                    q4=st.q4, separable_cost=[sep_cost[v] for v in perm],
                                    options=[options[v] for v in perm],
                                    n_best=st.heuristic_candidates)
        inv = np.argsort(perm)
        x: FloatArray | None = None
        best_obj = math.inf
        used: tuple[tuple[tuple[int, int], ...], ...] = tuple(() for _ in range(n_v))
        # without a start, stop early enough for the fallback command (its
        # recent cost) within the budget
        give_up = min(st.heuristic_share * st.time_limit_s,
                      st.time_limit_s - st.reserve_s - _p90(self._alt_cost))
        for rank, plan_p in enumerate(ranked):
            spent = self._clock() - t0
            if x is not None and spent >= st.heuristic_share * st.time_limit_s:
                break  # more candidates would eat HiGHS' share of the budget
            if x is None and rank > 0 and spent >= give_up:
                break  # keep the time for the fallback
            plan = VisitPlan(tuple(plan_p.visits[int(inv[v])] for v in range(n_v)),
                             plan_p.visited, plan_p.cost)
            p_end = penalty_rollout(p0, cpv.growth, plan.visited)[:, -1]
            attempts = [plan.visits]
            if rank == 0 and any(len(sq) > 1 for sq in plan.visits):
                # a second visit the LPs cannot confirm: retry with first visits only
                attempts.append(tuple(sq[:1] for sq in plan.visits))
            for visits in attempts:
                xc, guess = self._separate_start(prob, team, cpv, sep, visits, p_end, cp_pos,
                                                 is_di)
                if (xc is None and guess is None and rank == 0 and self._contracts
                        and self._contracts_hard and not self._probed
                        and self._contracts_infeasible(prob, team, cp_pos, is_di)):
                    # no trajectory keeps the plane contracts: the MILP is infeasible
                    self._infeasible_hint = True
                    return None, {}
                if (xc is None and rank == 0
                        and self._clock() - t0 < 0.5 * st.time_limit_s):
                    g_paths = guess if guess is not None else [
                        paths[v][visits[v]] if visits[v] in paths[v] else paths[v][()]
                        for v in range(n_v)]
                    fixed = self._fix_binaries(prob, cpv, sep, visits, g_paths)
                    xc = self._complete_lp(prob, fixed, t0)
                if xc is not None:
                    # candidates are compared by the true objective of the MILP
                    obj = float(prob.milp.objective_value(xc))
                    if obj < best_obj - 1e-9 * max(1.0, abs(obj)):
                        x, best_obj, used = xc, obj, visits
                    break
        vis = {team[v].vehicle_id: [(int(cpv.active[c]), k) for c, k in used[v]]
               for v in range(n_v)}
        return x, vis

    def _separate_start(self, prob: SubsystemProblem, team: Sequence[VehicleView],
                        cpv: CheckpointVars | None, sep: PairSeparation | None,
                        visits: Sequence[tuple[tuple[int, int], ...]], p_end: FloatArray,
                        cp_pos: FloatArray, is_di: NDArray[np.bool_]
                        ) -> tuple[FloatArray | None, list[FloatArray] | None]:
        """Per-vehicle trajectory LPs, then one LP with all trajectories fixed.

        Each vehicle's trajectory is planned alone (its dynamics, the planned
        visits as hard rows, L1 tracking of the current leg's checkpoint, then
        of a follow-up checkpoint), which is a ~100-column LP instead of the
        whole subsystem LP. Collision directions are read off the
        trajectories; the final LP only fills the auxiliary columns.

        Returns:
            ``(x, positions)``: the full start (or ``None``) and the per-vehicle
            trajectories (or ``None`` if one of them failed).
        """
        st = self.settings
        if not np.all(is_di):
            return None, None
        follow = _follow_ups(visits, p_end, cp_pos,
                             [np.asarray(v.state, float)[:prob.dim] for v in team])
        fixed: dict[int, float] = {}
        positions: list[FloatArray] = []
        rows: list[tuple[IntArray, FloatArray, float]] = []
        trajs = None
        xfull = np.zeros(prob.milp.num_cols)
        lp = self._team_lp(prob, team, visits, follow, cp_pos,
                           radius_m=0.0 if cpv is None else cpv.radius_m,
                           waypoints=[v.waypoint_m if st.q1 > 0 else None for v in team],
                           waypoint_weight=st.q1 / max(st.q2, 1e-9))
        if lp is None:
            return None, None
        for _ in range(3):
            trajs = lp.solve()
            if trajs is None:
                break
            _fill_trajectories(xfull, prob, trajs)
            if sep is None or not sep.b_dir.size or st.collision == "soft":
                break
            # trajectories planned apart may collide: separate the offending
            # pair-segments along their best direction and plan again
            new = _conflicts(sep, xfull)
            if not new:
                break
            rows.extend(new)
            if not lp.add(new):
                trajs = None
                break
        if trajs is None:
            return None, None
        for vv, traj in zip(prob.vehicles, trajs):
            for cols, key in ((vv.pos, "pos"), (vv.vel, "vel"), (vv.ctrl, "ctrl")):
                assert cols is not None
                fixed.update(zip(cols.ravel().tolist(), traj[key].ravel().tolist()))
            positions.append(traj["pos"])
        if cpv is not None:
            vis_ub = prob.milp.bounds(cpv.visit)[1]
            vals = np.zeros(cpv.visit.shape)
            for v, seq in enumerate(visits):
                for c, k in seq:
                    if vis_ub[v, c, k] > 0.5:
                        vals[v, c, k] = 1.0
            fixed.update(zip(cpv.visit.ravel().tolist(), vals.ravel().tolist()))
        if sep is not None and sep.b_dir.size:
            dirs = _collision_choice(sep, xfull, strict=True)
            if dirs is None:
                return None, positions
            fixed.update(dirs)
        cols = np.fromiter(fixed.keys(), dtype=np.int64, count=len(fixed))
        vals_f = np.fromiter(fixed.values(), dtype=float, count=len(fixed))
        lb, ub = prob.milp.bounds(cols)
        integ = np.flatnonzero(prob.milp.is_integer(np.arange(prob.milp.num_cols)))
        if np.setdiff1d(integ, cols).size:
            return None, positions
        # trajectories come from LPs with the same bounds; clip round-off only
        vals_f = np.clip(vals_f, lb, ub)
        x = solve_fixed_lp(prob.milp, cols, vals_f, integer_cols=integ,
                           time_limit_s=self._lp_limit_s, threads=st.threads)
        return x, positions

    def _team_lp(self, prob: SubsystemProblem, team: Sequence[VehicleView],
                 visits: Sequence[tuple[tuple[int, int], ...]], follow: Sequence[int],
                 cp_pos: FloatArray, *, radius_m: float,
                 waypoints: Sequence[FloatArray | None] | None = None,
                 waypoint_weight: float = 2.0) -> _TrajectoryLp | None:
        """:func:`_trajectories_lp` of this subsystem: its models, states, horizon,
        domain, floor (the full model's bounds) and neighbour-plane contracts."""
        st = self.settings
        return _trajectories_lp(prob.models, [np.asarray(v.state, float) for v in team],
                                visits, follow, cp_pos, radius_m=radius_m,
                                waypoints=waypoints, waypoint_weight=waypoint_weight,
                                horizon=prob.horizon, dt_s=prob.dt_s, n_d=prob.n_d,
                                domain=(st.domain_lb_m, st.domain_ub_m),
                                threads=st.threads, time_limit_s=self._lp_limit_s,
                                full_vehicles=prob.vehicles, full_milp=prob.milp,
                                contracts=self._contracts, d_col_m=st.d_col_m,
                                margin_m=st.collision_margin_m,
                                contracts_hard=self._contracts_hard)

    def _contracts_infeasible(self, prob: SubsystemProblem, team: Sequence[VehicleView],
                              cp_pos: FloatArray, is_di: NDArray[np.bool_]) -> bool:
        """True when the trajectory LP without any visit -- every vehicle's
        dynamics, the model's position bounds and the hard half of the
        neighbour-plane contracts, all rows of the subsystem MILP -- is proved
        infeasible: then so is the MILP, and HiGHS need not run."""
        self._probed = True
        if not np.all(is_di):
            return False
        n_v = len(team)
        lp = self._team_lp(prob, team, [() for _ in range(n_v)], [-1] * n_v, cp_pos,
                           radius_m=0.0)
        if lp is None:
            return False
        return lp.infeasible()

    def _maneuver_start(self, prob: SubsystemProblem, team: Sequence[VehicleView],
                        cpv: CheckpointVars | None, sep: PairSeparation | None,
                        *, max_combinations: int = 729, max_lps: int = 3
                        ) -> FloatArray | None:
        """A MIP start for teams with fixed-wings (no visits planned).

        Every fixed-wing gets the manoeuvres of
        :func:`~agents.control.fixed_wing.maneuvers` (hold heading and
        altitude -- the safe command --, climb/descend, turn left/right and
        their combinations), every double integrator its braking path; the
        combination whose collision certificates all hold (hard mode) and
        whose positions are nearest (L1) to the waypoints is completed by one
        LP with every binary fixed (partition copies from the simulated
        headings, collision directions from the positions, no visits). The
        manoeuvres are simulated with the MILP's own PWA model, so a certified
        combination is feasible in it. ``None`` if no combination certifies
        or the LP fails.
        """
        from agents.control.fixed_wing import FixedWing, copy_binaries, maneuvers

        st = self.settings
        milp = prob.milp
        n = prob.horizon
        options: list[list[tuple[dict[int, float], dict[int, float]]]] = []
        pos_opts: list[list[FloatArray]] = []
        pen_opts: list[list[float]] = []  # fixed-wing safety envelope (ranked first)
        domain = (st.domain_lb_m, st.domain_ub_m)
        for veh, vv, model in zip(team, prob.vehicles, prob.models):
            x0 = np.asarray(veh.state, dtype=float)
            opts: list[tuple[dict[int, float], dict[int, float]]] = []
            pos: list[FloatArray] = []
            pen: list[float] = []
            if isinstance(model, FixedWing):
                if "state" not in vv.extra:
                    return None
                for inputs, states in maneuvers(model.spec, x0, horizon=n, dt_s=prob.dt_s,
                                                discretization=model.discretization,
                                                heading=model.heading):
                    bins = copy_binaries(vv.extra, states[:n, 3], model.heading)
                    if bins is None:
                        continue
                    cont = dict(zip(vv.extra["state"].ravel().tolist(),
                                    states.ravel().tolist()))
                    cont.update(zip(vv.ctrl.ravel().tolist(), inputs.ravel().tolist()))
                    opts.append((cont, bins))
                    pos.append(states[:, :3])
                    pen.append(maneuver_penalty(model, states, prob.dt_s, domain))
            elif isinstance(model, DoubleIntegrator) and vv.vel is not None:
                dim = model.dim
                a, b = model.matrices(prob.dt_s)
                xs = np.empty((n + 1, 2 * dim))
                us = np.empty((n, dim))
                xs[0] = x0[:2 * dim]
                for k in range(n):
                    us[k] = np.clip(-xs[k, dim:] / prob.dt_s, -model.spec.u_max,
                                    model.spec.u_max)
                    xs[k + 1] = a @ xs[k] + b @ us[k]
                cont = dict(zip(vv.pos.ravel().tolist(), xs[:, :dim].ravel().tolist()))
                cont.update(zip(vv.vel.ravel().tolist(), xs[:, dim:].ravel().tolist()))
                cont.update(zip(vv.ctrl.ravel().tolist(), us.ravel().tolist()))
                opts.append((cont, {}))
                pos.append(xs[:, :dim])
                pen.append(0.0)
            else:
                return None
            if not opts:
                return None
            options.append(opts)
            pos_opts.append(pos)
            pen_opts.append(pen)
        combos = list(itertools.islice(itertools.product(*[range(len(o)) for o in options]),
                                       max_combinations))
        scored: list[tuple[float, float, tuple[int, ...]]] = []
        xg = np.zeros(milp.num_cols)
        for combo in combos:
            for v, c in enumerate(combo):
                xg[prob.vehicles[v].pos] = pos_opts[v][c]
            worst = 0.0
            if sep is not None and sep.b_dir.size:
                _, val = _best_directions(sep, xg)
                have = np.any(sep.b_dir >= 0, axis=2)
                worst = float(np.min(np.where(have, val, np.inf))) if have.any() else 0.0
            track = sum(pen_opts[v][c] for v, c in enumerate(combo))
            for v, c in enumerate(combo):
                wp = team[v].waypoint_m
                if wp is not None:
                    track += float(np.abs(pos_opts[v][c][1:] - np.asarray(wp)[None, :prob.dim]
                                          ).sum())
            scored.append((worst, track, combo))
        hard = st.collision == "hard"
        ok = [s for s in scored if s[0] >= -1e-7] if hard else scored
        if not ok:
            return None
        ok.sort(key=lambda s: (s[1], -s[0]) if hard else (-min(s[0], 0.0), s[1]))
        integ = np.flatnonzero(milp.is_integer(np.arange(milp.num_cols)))
        for _, _, combo in ok[:max_lps]:
            fixed: dict[int, float] = {}
            for v, c in enumerate(combo):
                cont, bins = options[v][c]
                fixed.update(bins)
                xg[prob.vehicles[v].pos] = pos_opts[v][c]
            if cpv is not None:
                # b^0 may be fixed to 1 (a visit now); every other visit starts at 0
                fixed.update(zip(cpv.visit.ravel().tolist(),
                                 milp.bounds(cpv.visit)[0].ravel().tolist()))
            if sep is not None and sep.b_dir.size:
                dirs = _collision_choice(sep, xg, strict=True)
                if dirs is None:
                    continue
                fixed.update(dirs)
            cols = np.fromiter(fixed.keys(), dtype=np.int64, count=len(fixed))
            if np.setdiff1d(integ, cols).size:
                return None  # integer columns of other terms: cannot set them
            vals = np.fromiter(fixed.values(), dtype=float, count=len(fixed))
            x = solve_fixed_lp(milp, cols, vals, integer_cols=integ,
                               time_limit_s=self._lp_limit_s, threads=st.threads)
            if x is not None:
                return x
        return None

    def _shifted_visits(self, team: Sequence[VehicleView], cpv: CheckpointVars
                        ) -> list[tuple[tuple[int, int], ...]]:
        """The previous plan's visits, one step later, in this model's indices."""
        out: list[tuple[tuple[int, int], ...]] = [() for _ in team]
        prev = self._prev
        if prev is None:
            return out
        where = {int(c): j for j, c in enumerate(cpv.active)}
        for v, veh in enumerate(team):
            seq = []
            for c, k in prev.visits.get(veh.vehicle_id, []):
                if k - 1 >= 1 and c in where:
                    seq.append((where[c], k - 1))
            out[v] = tuple(seq)
        return out

    def _fix_binaries(self, prob: SubsystemProblem, cpv: CheckpointVars,
                      sep: PairSeparation | None,
                      visits: Sequence[tuple[tuple[int, int], ...]],
                      paths: Sequence[FloatArray]) -> dict[int, float]:
        """Values for every integer column: planned visits 1, other visits 0,
        collision directions from the guessed paths."""
        milp = prob.milp
        fixed: dict[int, float] = {}
        vis_ub = milp.bounds(cpv.visit)[1]
        vals = np.zeros(cpv.visit.shape)
        for v, seq in enumerate(visits):
            for c, k in seq:
                if vis_ub[v, c, k] > 0.5:
                    vals[v, c, k] = 1.0
        fixed.update(zip(cpv.visit.ravel().tolist(), vals.ravel().tolist()))
        if sep is not None and sep.b_dir.size:
            xg = np.zeros(milp.num_cols)
            for vv, path in zip(prob.vehicles, paths):
                xg[vv.pos] = path
                if vv.vel is not None:  # straight legs: chord velocities, no input
                    xg[vv.vel[:-1]] = np.diff(path, axis=0) / prob.dt_s
            dirs = _collision_choice(sep, xg, strict=False)
            assert dirs is not None
            fixed.update(dirs)
        # any other integer column (extra terms, fixed-wing partitions): not fixed
        return fixed

    def _repair_start(self, prob: SubsystemProblem, start: FloatArray,
                      t0: float) -> FloatArray:
        """A start that pays first-step robustness slack (its trajectories were
        planned without those rows): keep its binaries, free the trajectories
        and re-solve the LP, which then trades the slack (``robust_weight`` per
        metre) against the other terms. If the slack stays above
        ``robust_slack_tol_m``, the cheaper of both is returned: HiGHS still
        starts from it and may find a plan that pays none; if not, the safety
        filter rejects the plan."""
        integ = np.flatnonzero(prob.milp.is_integer(np.arange(prob.milp.num_cols)))
        x = self._complete_lp(prob, dict(zip(integ.tolist(), start[integ].tolist())), t0)
        if x is None or prob.milp.objective_value(x) > prob.milp.objective_value(start):
            return start
        return x

    def _complete_lp(self, prob: SubsystemProblem, fixed: dict[int, float],
                     t0: float) -> FloatArray | None:
        """Solve the LP with the integer columns in ``fixed`` fixed; ``None`` if it fails."""
        st = self.settings
        milp = prob.milp
        cols = np.fromiter(fixed.keys(), dtype=np.int64, count=len(fixed))
        vals = np.fromiter(fixed.values(), dtype=float, count=len(fixed))
        integ = np.flatnonzero(milp.is_integer(np.arange(milp.num_cols)))
        if np.setdiff1d(integ, cols).size:
            return None  # integer columns the heuristic cannot set (other kinds)
        lb, ub = milp.bounds(cols)
        vals = np.clip(vals, lb, ub)
        return solve_fixed_lp(milp, cols, vals, integer_cols=integ,
                              time_limit_s=self._lp_limit_s, threads=st.threads)

    # --------------------------------------------------------------- results
    def _command(self, own: VehicleView, team: Sequence[VehicleView], prob: SubsystemProblem,
                 cpv: CheckpointVars | None, x: FloatArray, res: MilpResult,
                 source: Literal["mip", "heuristic", "previous", "safe"], reason: str,
                 t0: float,
                 t_build: float, t_end: float,
                 start_visits: dict[str, list[tuple[int, int]]] | None) -> MpcCommand:
        ownv = prob.vehicles[0]
        plans = prob.positions(x)
        if ownv.vel is not None:
            vel = x[ownv.vel[1]]
        elif "rates" in ownv.extra:
            vel = x[ownv.extra["rates"][1]]
        else:
            vel = np.full(prob.dim, np.nan)
        ctrl = x[ownv.ctrl[0]]
        visits: dict[str, list[tuple[int, int]]] = {v.vehicle_id: [] for v in team}
        if cpv is not None:
            b = np.round(x[cpv.visit]) > 0.5  # (V, Ca, K)
            for v, veh in enumerate(team):
                cs, ks = np.nonzero(b[v])
                order = np.argsort(ks, kind="stable")
                visits[veh.vehicle_id] = [(int(cpv.active[cs[o]]), int(ks[o])) for o in order]
            self._prev = _Previous(tuple(v.vehicle_id for v in team), cpv.active.copy(), visits)
        else:
            self._prev = _Previous(tuple(v.vehicle_id for v in team), np.empty(0, np.int64), {})
        self._prev.controls = x[ownv.ctrl]
        self._prev.velocities = x[ownv.vel] if ownv.vel is not None else None
        self._prev.plan_m = plans[0]
        status: MpcStatus = "optimal" if res.status == "optimal" and source == "mip" else "feasible"
        if status == "feasible" and not reason:
            reason = res.status
        n_bin = prob.milp.num_integer
        return MpcCommand(
            vehicle_id=own.vehicle_id, status=status, reason=reason, source=source,
            velocity=np.asarray(vel, float), control=np.asarray(ctrl, float),
            plan_m=plans[0],
            team_plans_m={v.vehicle_id: plans[n] for n, v in enumerate(team)},
            subsystem=tuple(v.vehicle_id for v in team),
            visits=tuple(visits[own.vehicle_id]),
            build_time_s=t_build - t0, solve_time_s=t_end - t_build, total_time_s=t_end - t0,
            mip_gap=float(res.mip_gap) if res.ok else math.inf,
            objective=float(prob.milp.objective_value(x)),
            rows=prob.milp.num_rows, cols=prob.milp.num_cols, binaries=n_bin)

    def _shifted_plan(self, own: VehicleView, ids: tuple[str, ...], why: str, t0: float,
                      t_build: float, prob: SubsystemProblem, *,
                      team: Sequence[VehicleView] = ()) -> MpcCommand | None:
        """The previous plan's next move (a plan that existed and was feasible for
        the predicted state), when this step's solve produced nothing -- unless
        that move could come within ``d_col`` + margin of what a teammate can reach
        within the step from its *current* state (then ``None``: brake/evade)."""
        prev = self._prev
        if (prev is None or prev.controls is None or prev.velocities is None
                or prev.plan_m is None):
            return None
        k = prev.age + 1
        if k >= prev.controls.shape[0]:
            return None
        st = self.settings
        clear = first_step_clearance(own.model, own.state, prev.controls[k], team[1:],
                                     dt_s=st.dt_s)
        if clear < st.d_col_m + st.collision_margin_m:
            self._log.warn("stale", "MPC for %s: the previous plan's next move is not clear "
                           "of the teammates (%.2f m < d_col + margin)", own.vehicle_id, clear)
            return None
        prev.age = k
        # later visits of the old plan are one step closer
        prev.visits = {vid: [(c, kk - 1) for c, kk in seq if kk - 1 >= 1]
                       for vid, seq in prev.visits.items()}
        plan = np.concatenate([prev.plan_m[k:], np.repeat(prev.plan_m[-1:], k, axis=0)])
        t_end = self._clock()
        return MpcCommand(
            vehicle_id=own.vehicle_id, status="feasible", reason=f"{why}; previous plan",
            source="previous", velocity=prev.velocities[k + 1].copy(),
            control=prev.controls[k].copy(), plan_m=plan,
            team_plans_m={own.vehicle_id: plan}, subsystem=ids,
            visits=tuple(prev.visits.get(own.vehicle_id, [])),
            build_time_s=t_build - t0, solve_time_s=t_end - t_build, total_time_s=t_end - t0,
            rows=prob.milp.num_rows, cols=prob.milp.num_cols, binaries=prob.milp.num_integer)

    def _fallback(self, own: VehicleView, ids: tuple[str, ...], reason: str, t0: float,
                  t_build: float, *, res: MilpResult | None = None,
                  prob: SubsystemProblem | None = None,
                  team: Sequence[VehicleView] = (),
                  everyone: Sequence[VehicleView] = ()) -> MpcCommand:
        """The safe command: for a double integrator among double-integrator
        teammates (``everyone``: all known, not only the subsystem) the
        :func:`cooperative_fallback`; for a fixed-wing among teammates the
        :func:`maneuver_fallback`; else braking / hold heading, with an
        :func:`evasive_control` move if braking is not clear of the subsystem."""
        st = self.settings
        self._prev = None
        vel, ctrl, plan = safe_command(own.model, own.state, dt_s=st.dt_s, horizon=st.horizon)
        mates = [tm for tm in team if tm.vehicle_id != own.vehicle_id]
        coop = None
        if (st.collision != "off" and isinstance(own.model, DoubleIntegrator)
                and (mates or everyone)):
            # the same separating planes as every teammate that falls back too;
            # above the floor margin where the LP allows, else the domain box
            domains = [(st.domain_lb_m, st.domain_ub_m)]
            if st.floor_margin_m is not None and st.domain_lb_m is not None:
                lb = (*st.domain_lb_m[:-1], st.domain_lb_m[-1] + st.floor_margin_m)
                domains.insert(0, (lb, st.domain_ub_m))
            try:
                for dom in domains:
                    coop = cooperative_fallback(
                        own, list(everyone) or mates, dt_s=st.dt_s, horizon=st.horizon,
                        n_d=st.n_d, d_col_m=st.d_col_m, margin_m=st.collision_margin_m,
                        domain=dom, time_limit_s=self._lp_limit_s, threads=st.threads)
                    if coop is not None:
                        break
            except Exception as exc:  # noqa: BLE001 - fall through to braking/evasion
                self._log.warn("coop", "MPC for %s: cooperative fallback failed: %s",
                               own.vehicle_id, exc)
                coop = None
        man = None
        if coop is None and getattr(own.model, "kind", "") == "fixed_wing":
            try:
                man = maneuver_fallback(own, mates if st.collision != "off" else [],
                                        dt_s=st.dt_s, horizon=st.horizon, d_col_m=st.d_col_m,
                                        margin_m=st.collision_margin_m,
                                        domain=(st.domain_lb_m, st.domain_ub_m))
            except Exception as exc:  # noqa: BLE001 - fall through to hold heading
                self._log.warn("coop", "MPC for %s: manoeuvre fallback failed: %s",
                               own.vehicle_id, exc)
        if coop is not None:
            vel, ctrl, plan, planned = coop
            reason = f"{reason}; separating planes ({planned:.2f} m planned)"
        elif man is not None:
            vel, ctrl, plan, planned = man
            reason = f"{reason}; joint evasive manoeuvre ({planned:.1f} m predicted)"
        elif mates and isinstance(own.model, DoubleIntegrator):
            clear = first_step_clearance(own.model, own.state, ctrl, mates, dt_s=st.dt_s)
            if clear < st.d_col_m + st.collision_margin_m:
                ev, ev_clear = evasive_control(own.model, own.state, mates, dt_s=st.dt_s)
                if ev_clear > clear:
                    vel, ctrl, plan = _coast_plan(own.model, own.state, ev, dt_s=st.dt_s,
                                                  horizon=st.horizon)
                    reason = f"{reason}; evasive ({ev_clear:.2f} m clear)"
        t_end = self._clock()
        return MpcCommand(
            vehicle_id=own.vehicle_id, status="fallback", reason=reason, source="safe",
            velocity=vel, control=ctrl, plan_m=plan, team_plans_m={own.vehicle_id: plan},
            subsystem=ids, build_time_s=t_build - t0, solve_time_s=t_end - t_build,
            total_time_s=t_end - t0,
            rows=prob.milp.num_rows if prob else 0, cols=prob.milp.num_cols if prob else 0,
            binaries=prob.milp.num_integer if prob else 0)


def _p90(samples: deque[float], prior: float = 0.0) -> float:
    """90th percentile of recent durations [s] (``prior`` without samples)."""
    if not samples:
        return prior
    s = sorted(samples)
    return s[int(0.9 * (len(s) - 1))]


def _known_mates(own: VehicleView, team: Sequence[VehicleView],
                 teammates: Sequence[VehicleView]) -> list[VehicleView]:
    """The subsystem's teammates and every other known teammate, once each."""
    out: dict[str, VehicleView] = {}
    for tm in [*team[1:], *teammates]:
        if tm.vehicle_id != own.vehicle_id and tm.vehicle_id not in out:
            out[tm.vehicle_id] = tm
    return list(out.values())


def _in_reach(lo: FloatArray, hi: FloatArray, cp_pos: FloatArray, radius_m: float,
              seq: Sequence[tuple[int, int]]) -> bool:
    """Whether every visit ``(c, k)`` of ``seq`` has checkpoint ``c`` within
    ``radius_m`` of the reachable box ``[lo[k], hi[k]]`` (the model's bounds)."""
    for c, k in seq:
        gap = np.maximum(np.maximum(lo[k] - cp_pos[c], 0.0), cp_pos[c] - hi[k])
        if float(np.linalg.norm(gap)) > radius_m:
            return False
    return True


def _follow_ups(visits: Sequence[tuple[tuple[int, int], ...]], p_end: FloatArray,
                cp_pos: FloatArray, pos0: Sequence[FloatArray]) -> list[int]:
    """Per vehicle the checkpoint to head for after its last planned visit.

    Greedy, vehicles that are free earliest first: the highest predicted
    penalty at the horizon's end among checkpoints nobody else heads for and
    not the one just visited; ties go to the nearest.
    """
    n_v, n_c = len(visits), cp_pos.shape[0]
    order = sorted(range(n_v), key=lambda v: visits[v][-1][1] if visits[v] else -1)
    taken: set[int] = set()
    out = [-1] * n_v
    for v in order:
        here = cp_pos[visits[v][-1][0]] if visits[v] else pos0[v]
        last = visits[v][-1][0] if visits[v] else -1
        best, key = -1, (-np.inf, 0.0)
        for c in range(n_c):
            if c == last or c in taken:
                continue
            cand = (float(p_end[c]), -float(np.linalg.norm(cp_pos[c] - here)))
            if cand > key:
                best, key = c, cand
        if best < 0:
            best = last
        out[v] = best
        if best >= 0:
            taken.add(best)
    return out


def _trajectories_lp(models: Sequence[VehicleModel], states: Sequence[FloatArray],
                     visits: Sequence[tuple[tuple[int, int], ...]], follow: Sequence[int],
                     cp_pos: FloatArray, *, radius_m: float, horizon: int, dt_s: float,
                     n_d: int,
                     domain: tuple[tuple[float, float, float] | None,
                                   tuple[float, float, float] | None],
                     threads: int, time_limit_s: float = 0.05,
                     full_vehicles: Sequence[VehicleVars] = (),
                     waypoints: Sequence[FloatArray | None] | None = None,
                     waypoint_weight: float = 2.0,
                     full_milp: Milp | None = None,
                     contracts: Sequence[tuple[int, FloatArray, float]] = (),
                     d_col_m: float = 0.0, margin_m: float = 0.0,
                     contract_weight: float = 1.0e3, samples: int = 4,
                     contracts_hard: bool = True,
                     ) -> _TrajectoryLp | None:
    """Every vehicle's trajectory through its planned visits (one LP of ~100
    columns per vehicle, coupled only by separation rows added later with
    :meth:`_TrajectoryLp.add` in terms of ``full_vehicles``' columns).

    Rows: the vehicles' dynamics and, per planned visit ``(c, k)``, the
    linearized distance rows ``g . (p^k - c) <= r`` (the same test the full
    model uses). Objective: L1 distance of every step to the checkpoint of the
    current leg, after the last visit to the follow-up checkpoint, plus
    ``waypoint_weight`` times the L1 distance to the vehicle's waypoint, if any
    (without visits and follow-up, the waypoint alone; neither: hover).

    With ``full_milp`` (the subsystem MILP that ``full_vehicles`` index), the
    positions get that model's column bounds too (domain box and floor), and
    the neighbour-plane ``contracts`` of :func:`~agents.control.safety.plane_contracts`
    the same rows as :func:`~agents.control.safety.add_plane_contracts` adds
    there (``d_col / 2`` hard, the margin half soft at ``contract_weight`` per
    metre; with ``contracts_hard`` false all of it soft, as the model then
    has it): trajectories planned without them make the fixed-binary LP of the
    full model infeasible for every candidate (measured: 7 % of the 4-vehicle
    steps had no MIP start).
    """
    m = Milp()
    dlb, dub = domain
    g = None
    out_vars: list[VehicleVars] = []
    wps = list(waypoints) if waypoints is not None else [None] * len(models)
    for model, state, seq, fol, wp in zip(models, states, visits, follow, wps):
        vv = model.add_to(m, horizon=horizon, dt_s=dt_s, x0=state,
                          pos_lb=None if dlb is None else np.asarray(dlb),
                          pos_ub=None if dub is None else np.asarray(dub))
        if vv.vel is None:
            return None
        if full_milp is not None and len(out_vars) < len(full_vehicles):
            flb, fub = full_milp.bounds(full_vehicles[len(out_vars)].pos[1:])
            olb, oub = m.bounds(vv.pos[1:])
            m.set_bounds(vv.pos[1:], lb=np.maximum(olb, flb), ub=np.minimum(oub, fub))
        if g is None:
            g = directions(vv.dim, n_d)
        tgt = np.empty((horizon + 1, vv.dim))
        k_prev = 0
        for c, k in seq:
            if k >= 1:
                m.add_rows(np.repeat(vv.pos[k][None, :], g.shape[0], axis=0), g,
                           ub=radius_m + g @ cp_pos[c])
            tgt[k_prev:k + 1] = cp_pos[c]
            k_prev = k + 1
        tgt[k_prev:] = cp_pos[fol] if fol >= 0 else np.asarray(state, float)[:vv.dim]
        if wp is None or seq or fol >= 0:
            m.add_abs(vv.pos[1:].reshape(-1, 1), 1.0, const=-tgt[1:].ravel(), weight=1.0)
        if wp is not None:
            w = np.broadcast_to(np.asarray(wp, float)[None, :vv.dim], (horizon, vv.dim))
            m.add_abs(vv.pos[1:].reshape(-1, 1), 1.0, const=-w.ravel(),
                      weight=float(waypoint_weight))
        out_vars.append(vv)
    tau = np.linspace(0.0, dt_s, samples + 1)[1:]
    for i, gc, sc in contracts:
        if not 0 <= i < len(out_vars):
            continue
        model, vv = models[i], out_vars[i]
        assert isinstance(model, DoubleIntegrator) and vv.vel is not None
        sag = float(np.linalg.norm(model.spec.u_max)) * (dt_s / samples) ** 2 / 8.0
        need = sc + 0.5 * d_col_m + sag + 0.5 * margin_m
        e2 = m.add_vars((horizon, samples), lb=0.0, ub=0.5 * margin_m, cost=contract_weight)
        e1 = None if contracts_hard else m.add_vars((horizon, samples), lb=0.0,
                                                    cost=contract_weight)
        idx, cof = contract_rows(vv, gc, tau, e2 if e1 is None else (e2, e1))
        # a little above the requirement, so the fixed LP is feasible too
        m.add_rows(idx, cof, lb=need + 1e-6)
    try:
        return _TrajectoryLp(m, out_vars, full_vehicles, time_limit_s=time_limit_s,
                             threads=threads)
    except Exception as exc:  # noqa: BLE001 - the heuristic is optional
        logger.debug("trajectory LP setup failed: %s", exc)
        return None


class _TrajectoryLp:
    """The trajectory LP held in one HiGHS instance: separation rows are added
    to it and it is re-solved from the previous basis (dual simplex hot start)
    instead of being rebuilt."""

    def __init__(self, m: Milp, out_vars: list[VehicleVars],
                 full_vehicles: Sequence[VehicleVars], *, time_limit_s: float,
                 threads: int) -> None:
        self.vars = out_vars
        self.ncols = m.num_cols
        self.h = m.to_highs()
        self.h.setOptionValue("time_limit", float(max(time_limit_s, 0.0)))
        self.h.setOptionValue("threads", int(threads))
        self.h.setOptionValue("solver", "simplex")
        self.colmap = np.empty(0, np.int64)
        if full_vehicles:
            top = max(int(max(np.max(c) for c in (v.pos, v.vel, v.ctrl) if c is not None))
                      for v in full_vehicles)
            self.colmap = np.full(top + 1, -1, np.int64)
            for fv, ov in zip(full_vehicles, out_vars):
                for key in ("pos", "vel", "ctrl"):
                    fc, oc = getattr(fv, key), getattr(ov, key)
                    if fc is not None and oc is not None:
                        self.colmap[fc.ravel()] = oc.ravel()

    def add(self, separations: Sequence[tuple[IntArray, FloatArray, float]]) -> bool:
        """Add rows ``cof . x[idx] >= rhs`` (full-model columns); False if unmappable."""
        for idx, cof, rhs in separations:
            nz = cof != 0.0
            if idx[nz].size and int(idx[nz].max()) >= self.colmap.size:
                return False
            cols = self.colmap[idx[nz]]
            if np.any(cols < 0):
                return False
            # a little above the requirement, so the fixed LP is feasible too
            self.h.addRow(float(rhs) + 1e-6, highspy.kHighsInf, int(cols.size),
                          cols.astype(np.int32), np.ascontiguousarray(cof[nz], dtype=float))
        return True

    def infeasible(self) -> bool:
        """Solve; True only if HiGHS proves the LP infeasible."""
        try:
            self.h.run()
            return bool(self.h.getModelStatus() == highspy.HighsModelStatus.kInfeasible)
        except Exception as exc:  # noqa: BLE001
            logger.debug("trajectory LP failed: %s", exc)
            return False

    def solve(self) -> list[dict[str, FloatArray]] | None:
        """Per vehicle ``{"pos", "vel", "ctrl"}``, or ``None`` unless optimal."""
        try:
            self.h.run()
            if self.h.getModelStatus() != highspy.HighsModelStatus.kOptimal:
                return None
            x = np.asarray(self.h.getSolution().col_value, dtype=float)[: self.ncols]
        except Exception as exc:  # noqa: BLE001
            logger.debug("trajectory LP failed: %s", exc)
            return None
        return [{"pos": x[vv.pos], "vel": x[vv.vel], "ctrl": x[vv.ctrl]}  # type: ignore[index]
                for vv in self.vars]


def _fill_trajectories(x: FloatArray, prob: SubsystemProblem,
                       trajs: Sequence[dict[str, FloatArray]]) -> None:
    """Write the trajectory LPs' pos/vel/ctrl into the full column vector ``x``."""
    for vv, traj in zip(prob.vehicles, trajs):
        x[vv.pos] = traj["pos"]
        x[vv.ctrl] = traj["ctrl"]
        if vv.vel is not None:
            x[vv.vel] = traj["vel"]


def _best_directions(sep: PairSeparation, x: FloatArray) -> tuple[IntArray, FloatArray]:
    """Per pair-step the direction with the largest certificate slack at ``x``
    (among those with binaries) and that slack (``-inf`` where none)."""
    sl = np.where(sep.b_dir >= 0, sep.slack(x), -np.inf)
    best = np.argmax(sl, axis=2)
    return best, np.take_along_axis(sl, best[..., None], axis=2)[..., 0]


def _conflicts(sep: PairSeparation, x: FloatArray, *, tol: float = 1e-7
               ) -> list[tuple[IntArray, FloatArray, float]]:
    """Separation rows ``(idx, cof, rhs)`` for the pair-steps whose best direction
    misses its requirement at ``x``: every sample of that direction."""
    assert sep.sample_idx is not None and sep.sample_cof is not None
    assert sep.sample_rhs is not None
    best, val = _best_directions(sep, x)
    out = []
    for p, kk in zip(*np.nonzero(np.isfinite(val) & (val < -tol))):
        gi = int(best[p, kk])
        for smp in range(sep.sample_idx.shape[2]):
            out.append((sep.sample_idx[p, kk, smp].copy(), sep.sample_cof[p, kk, gi, smp].copy(),
                        float(sep.sample_rhs[p, kk, gi, smp])))
    return out


def _collision_choice(sep: PairSeparation, x: FloatArray, *, strict: bool,
                      tol: float = 1e-7) -> dict[int, float] | None:
    """Values of the collision binaries for the trajectory columns set in ``x``.

    Per pair-step with binaries, the direction with the largest certificate
    slack gets ``b = 0``, the others 1. With ``strict``, ``None`` is returned
    when that direction does not certify (hard mode) -- the trajectories
    collide; soft mode then pays the violation binary.
    """
    out: dict[int, float] = {}
    soft = bool(np.any(sep.b >= 0))
    best, val = _best_directions(sep, x)
    for p in range(len(sep.pairs)):
        bd = sep.b_dir[p]
        have = bd >= 0
        for kk in range(bd.shape[0]):
            if not have[kk].any():
                continue
            ok = val[p, kk] >= -tol
            if strict and not ok and not (soft and sep.b[p, kk] >= 0):
                return None
            violate = strict and not ok
            for gi in np.flatnonzero(have[kk]):
                out[int(bd[kk, gi])] = 1.0 if (violate or gi != best[p, kk]) else 0.0
            if sep.b[p, kk] >= 0:
                out[int(sep.b[p, kk])] = 1.0 if violate else 0.0
    return out
