"""Communication bridge: goal points of relay vehicles, thesis sec. 4.6.2 (Fig. 4.13).

In the thesis, quadrotors serve as routers between a fixed-wing and a quadrotor
sensor UAV that are too far apart to talk directly: each router computes
target positions evenly distributed on the line between the last waypoints of
the two sensors' current sequences, and the MPC occupies them (the goal-point
logic of the target observation problem, sec. 2.5).

That needs every router to know both sensors' waypoints, which the thesis gets
"as long as an intact connection to all other team members exists", i.e. by
multi-hop forwarding. Here messages travel one hop (a teammate is heard only
within ``d_com``, agents/sim/comm.py) and agents do not forward, so a router in
the middle of the chain never hears the sensors. The rule is therefore local:
each bridge vehicle is told its two neighbours in the chain (scenario field
``connect``) and holds the **midpoint** of where they are (bridge neighbours:
their last known position; sensor neighbours: the last waypoint of their
current sequence, as in the thesis). For a chain ``s1 - b1 - ... - bn - s2``
the fixed point of this rule is exactly the thesis' targets, ``n`` points
evenly spaced on the line ``s1 s2``, and every hop is ``|s1 s2| / (n + 1)``:
the chain holds as long as the sensors are less than ``(n + 1) d_com`` apart.
The assignment of routers to targets is fixed by the chain order instead of
the thesis' cooperative assignment (which needs the common target set).

A neighbour not heard recently is placed where it was last known, extrapolated
at its last velocity for at most ``max_extrapolation_s`` (the thesis' "last
known waypoints or an estimate of their location"); one never heard is at its
start position from the mission document.

Pure numerics: no I/O, time is passed in. The cascade hands the goal to the MPC
as the bridge vehicle's own goal point (the waypoint-following term (4.6),
which is the assigned goal-point cost of (2.42), ``q1 sum_k d(p^k, goal)``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

__all__ = ["BridgeRole", "Known", "anchor", "bridge_goal", "bridge_role", "link_components",
           "connected_fraction"]


class _StateLike(Protocol):
    @property
    def t_s(self) -> float: ...
    @property
    def pos_enu_m(self) -> Sequence[float]: ...
    @property
    def vel_enu_m_s(self) -> Sequence[float]: ...


class _WaypointsLike(Protocol):
    @property
    def points(self) -> Sequence[Sequence[float]]: ...


class Known(Protocol):
    """What a vehicle knows of a teammate: its last State and Waypoints (or None)."""

    @property
    def state(self) -> _StateLike | None: ...
    @property
    def waypoints(self) -> _WaypointsLike | None: ...


@dataclass(frozen=True)
class BridgeRole:
    """A relay vehicle's task.

    Attributes:
        connect: the two vehicle ids this vehicle keeps linked (its chain neighbours).
        sensors: which of the two are sensor vehicles (their last designed
            waypoint is their anchor) -- the others are bridges (their position).
        starts_m: start positions [m] of the two (used until one is heard).
        lb_m, ub_m: box the goal is clipped into [m] (the domain, with the
            lower z raised off the ground).
        max_extrapolation_s: longest constant-velocity extrapolation of a
            neighbour's last known state [s].
    """

    connect: tuple[str, str]
    sensors: frozenset[str]
    starts_m: tuple[tuple[float, float, float], tuple[float, float, float]]
    lb_m: tuple[float, float, float]
    ub_m: tuple[float, float, float]
    max_extrapolation_s: float = 10.0

    def __post_init__(self) -> None:
        if len(self.connect) != 2 or self.connect[0] == self.connect[1]:
            raise ValueError(f"connect must name two different vehicles, got {self.connect}")
        if not all(lo <= hi for lo, hi in zip(self.lb_m, self.ub_m)):
            raise ValueError("lb_m must be <= ub_m")
        if not self.max_extrapolation_s >= 0.0:
            raise ValueError("max_extrapolation_s must be >= 0")


def bridge_role(scenario: Any, vehicle_id: str, *, z_floor_m: float = 5.0,
                max_extrapolation_s: float = 10.0) -> BridgeRole | None:
    """The :class:`BridgeRole` of ``vehicle_id`` in a parsed scenario, or None (a sensor).

    Args:
        scenario: an :class:`agents.protocol.scenario.Scenario`.
        vehicle_id: the vehicle.
        z_floor_m: goals stay at least this high where the domain allows [m].
        max_extrapolation_s: see :class:`BridgeRole`.
    """
    by_id = {v.id: v for v in scenario.vehicles}
    me = by_id[vehicle_id]
    if getattr(me, "role", "sensor") != "bridge" or me.connect is None:
        return None
    a, b = me.connect
    d = scenario.domain
    z_lo = min(max(float(d.z[0]), z_floor_m), 0.5 * (float(d.z[0]) + float(d.z[1])))
    sensors = frozenset(v for v in (a, b) if getattr(by_id[v], "role", "sensor") != "bridge")
    return BridgeRole(
        connect=(a, b), sensors=sensors,
        starts_m=(tuple(float(x) for x in by_id[a].start),  # type: ignore[arg-type]
                  tuple(float(x) for x in by_id[b].start)),
        lb_m=(float(d.x[0]), float(d.y[0]), z_lo),
        ub_m=(float(d.x[1]), float(d.y[1]), float(d.z[1])),
        max_extrapolation_s=max_extrapolation_s)


def anchor(known: Known | None, start_m: Sequence[float], now_s: float, *, sensor: bool,
           max_extrapolation_s: float) -> FloatArray:
    """Where a chain neighbour is taken to be at ``now_s`` [m].

    Sensor with a waypoint sequence whose last point is not yet due: that last
    waypoint (thesis sec. 4.6.2). Otherwise its last known state, moved on at
    its velocity for at most ``max_extrapolation_s``; a sensor whose sequence
    has expired and whose state is older than the sequence keeps the last
    waypoint. Never heard of: ``start_m``.
    """
    state = None if known is None else known.state
    wps = None if known is None else known.waypoints
    last_wp: FloatArray | None = None
    if sensor and wps is not None and len(wps.points):
        last_wp = np.asarray(wps.points[-1], dtype=float)
        if last_wp.shape[0] >= 4 and last_wp[3] >= now_s - 1e-9:
            return last_wp[0:3].copy()
    if state is not None and math.isfinite(state.t_s):
        if last_wp is not None and last_wp.shape[0] >= 4 and state.t_s < last_wp[3]:
            return last_wp[0:3].copy()
        age = min(max(0.0, now_s - state.t_s), max_extrapolation_s)
        return (np.asarray(state.pos_enu_m, dtype=float)
                + age * np.asarray(state.vel_enu_m_s, dtype=float))
    if last_wp is not None:
        return last_wp[0:3].copy()
    return np.asarray(start_m, dtype=float).copy()


def bridge_goal(role: BridgeRole, now_s: float, known: Mapping[str, Known]) -> FloatArray:
    """The bridge vehicle's goal point [m]: the midpoint of its two neighbours' anchors.

    Args:
        role: the vehicle's :class:`BridgeRole`.
        now_s: mission time [s].
        known: teammate id -> what this vehicle knows of it (missing: never heard).
    """
    pts = [anchor(known.get(vid), role.starts_m[i], now_s, sensor=vid in role.sensors,
                  max_extrapolation_s=role.max_extrapolation_s)
           for i, vid in enumerate(role.connect)]
    mid = 0.5 * (pts[0] + pts[1])
    return np.clip(mid, np.asarray(role.lb_m), np.asarray(role.ub_m))


# ------------------------------------------------------------ link graph
def link_components(positions_m: Mapping[str, Sequence[float]], range_m: float) -> list[set[str]]:
    """Connected components of the communication graph (edge: distance <= range)."""
    ids = sorted(positions_m)
    if not ids:
        return []
    p = np.array([positions_m[v] for v in ids], dtype=float).reshape(len(ids), -1)
    adj = np.linalg.norm(p[:, None, :] - p[None, :, :], axis=-1) <= range_m
    seen = np.zeros(len(ids), dtype=bool)
    out: list[set[str]] = []
    for s in range(len(ids)):
        if seen[s]:
            continue
        comp, stack = {s}, [s]
        seen[s] = True
        while stack:
            i = stack.pop()
            for j in np.flatnonzero(adj[i] & ~seen):
                seen[j] = True
                comp.add(int(j))
                stack.append(int(j))
        out.append({ids[i] for i in comp})
    return out


def connected_fraction(trajectories: Mapping[str, Sequence[Sequence[float]]], range_m: float,
                       *, pair: tuple[str, str] | None = None) -> float:
    """Fraction of the sampled times at which the team (or ``pair``) is linked, multi-hop.

    Args:
        trajectories: vehicle -> ``[t, x, y, z]`` rows (the result document's
            ``trajectories``); at each sampled time the vehicles with a sample
            then form the graph (a lost vehicle drops out).
        range_m: communication range d_com [m].
        pair: two vehicles that must be in one component (default: everyone
            present in a single component).
    """
    rows = {v: {float(r[0]): r[1:4] for r in tr} for v, tr in trajectories.items()}
    times = sorted(set().union(*(set(r) for r in rows.values()))) if rows else []
    if not times:
        return math.nan
    ok = 0
    for t in times:
        comps = link_components({v: r[t] for v, r in rows.items() if t in r}, range_m)
        if pair is None:
            ok += len(comps) == 1
        else:
            ok += any(pair[0] in c and pair[1] in c for c in comps)
    return ok / len(times)
