"""Communication bridge: goal points of relay vehicles, thesis sec. 4.6.2 (Fig. 4.13).

In the thesis, quadrotors serve as routers between a fixed-wing and a quadrotor
sensor UAV that are too far apart to talk directly: each router computes
target positions evenly distributed on the line between the two sensors, and
the MPC occupies them (the goal-point logic of the target observation problem,
sec. 2.5). That needs every router to know both sensors, which the thesis gets
"as long as an intact connection to all other team members exists": by
multi-hop forwarding. Here the agent process relays (agents/agent/process.py):
a bridge asks each teammate in range every control step for its view of the
team (the newest State and Waypoints it holds of everyone, heard directly or
relayed to it; ``HistoryRequest.team``), so knowledge of a sensor travels one
hop per step along the chain and every router knows both ends.

**Chain rule** (the scenario's ``connect`` fields form one chain
``s1 - b1 - ... - bn - s2`` with sensors at both ends; :func:`bridge_role`
walks it): router ``b_i`` takes target ``i`` of ``n`` evenly spaced on the line
between the two sensors' anchors, ``s1 + i / (n + 1) (s2 - s1)``, every hop
``|s1 s2| / (n + 1)``: the chain holds while the sensors are less than
``(n + 1) d_com`` apart. A sensor's anchor is where it will be ``lead_s``
ahead: its newest known state moved on at its velocity (the routers are
slower than a fixed-wing and the link is needed where the sensor *is*, not at
the end of its waypoint sequence, which is the thesis' anchor and lies up to a
whole sequence ahead). Its age is capped at ``max_extrapolation_s``: a sensor
heard of by nobody for long (out of reach of the whole chain, or lost) is
taken to stay near its last known place, which the chain then reaches for. No
state yet: the last waypoint of its sequence, else its start. The assignment
of routers to targets is fixed by the chain order instead of the thesis'
cooperative assignment.

**Local rule** (``connect`` that does not form such a chain): the router holds
the **midpoint** of its two ``connect`` neighbours (bridge neighbours: their
last known position; sensor neighbours: the last waypoint of their current
sequence, as in the thesis); its fixed point on a chain is the same set of
evenly spaced targets.

Pure numerics: no I/O, time is passed in. The cascade hands the goal to the MPC
as the bridge vehicle's own goal point (the waypoint-following term (4.6),
which is the assigned goal-point cost of (2.42), ``q1 sum_k d(p^k, goal)``).
What a vehicle knows of its teammates comes from the cascade (what it heard
directly) and from ``BridgeRole.board`` (what the agent process learned,
directly or relayed); the newest of the two counts.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

__all__ = ["BridgeRole", "Known", "anchor", "bridge_goal", "bridge_role", "chain_targets",
           "connected_fraction", "link_components", "merge_known", "sensor_anchor"]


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
        chain: the whole chain ``(s1, b1, ..., bn, s2)``, sensors at the ends,
            this vehicle among the bridges (chain rule); empty: local rule.
        chain_starts_m: start positions of the chain's vehicles [m].
        lead_s, lead_cap_m: chain rule: a sensor is anchored where it will
            be this far ahead [s], at most this far from where it is [m].
        range_m: communication range d_com [m] (inf: unknown; even spacing).
        hop_margin: a hop between relays is kept within this share of d_com.
        relay_speed_m_s: this relay's top speed [m/s]; a sensor faster than
            ``fast_factor`` times it gets the short hop (:func:`chain_spacing`).
        board: what the agent process knows of each teammate (direct or
            relayed; a live mapping it keeps updating), merged with what the
            cascade passes to :func:`bridge_goal`.
    """

    connect: tuple[str, str]
    sensors: frozenset[str]
    starts_m: tuple[tuple[float, float, float], tuple[float, float, float]]
    lb_m: tuple[float, float, float]
    ub_m: tuple[float, float, float]
    max_extrapolation_s: float = 10.0
    chain: tuple[str, ...] = ()
    chain_starts_m: tuple[tuple[float, float, float], ...] = ()
    lead_s: float = 8.0
    lead_cap_m: float = 100.0
    range_m: float = math.inf
    hop_margin: float = 0.9
    relay_speed_m_s: float = math.inf
    fast_factor: float = 1.2
    board: Mapping[str, Known] | None = field(default=None, compare=False, hash=False,
                                              repr=False)

    @property
    def chain_index(self) -> int:
        """This vehicle's place in :attr:`chain` (0 if there is none)."""
        for i in range(1, len(self.chain) - 1):
            if {self.chain[i - 1], self.chain[i + 1]} == set(self.connect):
                return i
        return 0

    def __post_init__(self) -> None:
        if len(self.connect) != 2 or self.connect[0] == self.connect[1]:
            raise ValueError(f"connect must name two different vehicles, got {self.connect}")
        if not all(lo <= hi for lo, hi in zip(self.lb_m, self.ub_m)):
            raise ValueError("lb_m must be <= ub_m")
        if not self.max_extrapolation_s >= 0.0:
            raise ValueError("max_extrapolation_s must be >= 0")
        if not self.lead_s >= 0.0:
            raise ValueError("lead_s must be >= 0")
        if self.chain:
            if len(self.chain) < 3 or len(set(self.chain)) != len(self.chain):
                raise ValueError(f"chain must list >= 3 different vehicles, got {self.chain}")
            if len(self.chain_starts_m) != len(self.chain):
                raise ValueError("chain_starts_m needs one start per chain vehicle")
            nb = {self.chain[self.chain_index - 1], self.chain[self.chain_index + 1]} \
                if 0 < self.chain_index < len(self.chain) - 1 else set()
            if nb != set(self.connect):
                raise ValueError(f"chain {self.chain}: the vehicle between {self.connect} is "
                                 "not a bridge of it")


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
    chain = _chain(by_id, vehicle_id)
    return BridgeRole(
        connect=(a, b), sensors=sensors,
        starts_m=(tuple(float(x) for x in by_id[a].start),  # type: ignore[arg-type]
                  tuple(float(x) for x in by_id[b].start)),
        lb_m=(float(d.x[0]), float(d.y[0]), z_lo),
        ub_m=(float(d.x[1]), float(d.y[1]), float(d.z[1])),
        max_extrapolation_s=max_extrapolation_s, chain=chain,
        range_m=float(scenario.comm.range), relay_speed_m_s=float(getattr(me, "v_max", math.inf)),
        chain_starts_m=tuple(tuple(float(x) for x in by_id[v].start)  # type: ignore[misc]
                             for v in chain))


def _is_bridge(v: Any) -> bool:
    return getattr(v, "role", "sensor") == "bridge" and getattr(v, "connect", None) is not None


def _chain(by_id: Mapping[str, Any], vehicle_id: str) -> tuple[str, ...]:
    """The chain ``(s1, ..., me, ..., s2)`` through ``vehicle_id``; () if not a clean chain.

    Walks from the vehicle along ``connect`` both ways: each bridge met must name
    the one it was reached from, and each walk must end at a sensor (no cycle,
    no fork).
    """
    halves: list[list[str]] = []
    for first in by_id[vehicle_id].connect:
        prev, cur, path = vehicle_id, str(first), []
        while True:
            if cur in path or cur == vehicle_id or cur not in by_id:
                return ()
            path.append(cur)
            v = by_id[cur]
            if not _is_bridge(v):
                break
            nxt = [str(x) for x in v.connect]
            if prev not in nxt:
                return ()
            prev, cur = cur, nxt[1] if nxt[0] == prev else nxt[0]
        halves.append(path)
    left, right = halves
    chain = (*reversed(left), vehicle_id, *right)
    if len(set(chain)) != len(chain):
        return ()
    # one orientation for every bridge of the chain (the targets do not depend on it)
    return tuple(chain) if chain[0] <= chain[-1] else tuple(reversed(chain))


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


@dataclass(frozen=True)
class _Merged:
    state: _StateLike | None
    waypoints: _WaypointsLike | None


def _t(x: Any) -> float:
    t = getattr(x, "t_s", None) if x is not None else None
    return float(t) if t is not None else -math.inf


def merge_known(*sources: Mapping[str, Known] | None) -> dict[str, Known]:
    """Per teammate, the newest state and the newest waypoints of any source (by ``t_s``)."""
    out: dict[str, Known] = {}
    for src in sources:
        if not src:
            continue
        for vid, k in list(src.items()):
            old = out.get(vid)
            if old is None:
                out[vid] = k
                continue
            st = k.state if _t(k.state) > _t(old.state) else old.state
            wp = k.waypoints if _t(k.waypoints) > _t(old.waypoints) else old.waypoints
            out[vid] = _Merged(st, wp)
    return out


def sensor_anchor(known: Known | None, start_m: Sequence[float], now_s: float, *,
                  lead_s: float, lead_cap_m: float = math.inf,
                  max_extrapolation_s: float) -> tuple[FloatArray, float]:
    """Chain rule: where a sensor is taken to be [m], and its speed [m/s].

    Its newest known state moved on at its velocity for its age (capped at
    ``max_extrapolation_s``: a sensor not heard of for long is taken to stay
    near its last known place), plus a lead of ``lead_s`` at that velocity,
    at most ``lead_cap_m`` long (so a relay waits where a fast sensor is
    going, still in range of where it is); no lead once the age is capped. No
    state: the last waypoint of its sequence; nothing at all: ``start_m``
    (speed 0 then).
    """
    state = None if known is None else known.state
    if state is not None and math.isfinite(state.t_s):
        vel = np.asarray(state.vel_enu_m_s, dtype=float)
        age = min(max(0.0, now_s - state.t_s), max_extrapolation_s)
        p = np.asarray(state.pos_enu_m, dtype=float) + age * vel
        if age < max_extrapolation_s:
            lead = lead_s * vel
            norm = float(np.linalg.norm(lead))
            if norm > lead_cap_m:
                lead *= lead_cap_m / norm
            p = p + lead
        return p, float(np.linalg.norm(vel))
    wps = None if known is None else known.waypoints
    if wps is not None and len(wps.points):
        return np.asarray(wps.points[-1], dtype=float)[0:3].copy(), 0.0
    return np.asarray(start_m, dtype=float).copy(), 0.0


def chain_spacing(distance_m: float, n: int, *, hop_max_m: float,
                  fast_end: int | None) -> FloatArray:
    """Fractions ``(n,)`` of the way from sensor 0 to sensor 1 where the ``n`` relays go.

    Evenly spaced (the thesis' targets) unless one end is a sensor faster than
    the relays (``fast_end`` 0 or 1): then the hop to it is as short as the
    others allow -- every other hop at most ``hop_max_m`` -- so the link to the
    vehicle the relays cannot keep up with has the most slack (with the
    sensors less than ``n hop_max_m`` apart the last relay sits on the fast
    sensor's anchor).
    """
    even = np.arange(1, n + 1, dtype=float) / (n + 1)
    if fast_end is None or not math.isfinite(hop_max_m) or distance_m <= 0.0:
        return even
    h_fast = max(0.0, distance_m - n * hop_max_m)
    h = (distance_m - h_fast) / n
    from_slow = np.arange(1, n + 1, dtype=float) * h / distance_m
    return from_slow if fast_end == 1 else (1.0 - from_slow)[::-1]


def chain_targets(role: BridgeRole, now_s: float, known: Mapping[str, Known]) -> FloatArray:
    """Chain rule: the ``n`` targets on the line between the chain's two sensors [m].

    Row ``i - 1`` is the target of the chain's ``i``-th vehicle (its ``i``-th
    bridge); spacing: :func:`chain_spacing`.
    """
    if not role.chain:
        raise ValueError("chain_targets needs a role with a chain")
    ends = [sensor_anchor(known.get(role.chain[j]), role.chain_starts_m[j], now_s,
                          lead_s=role.lead_s, lead_cap_m=role.lead_cap_m,
                          max_extrapolation_s=role.max_extrapolation_s)
            for j in (0, len(role.chain) - 1)]
    (p0, v0), (p1, v1) = ends
    n = len(role.chain) - 2
    fast: int | None = None
    if max(v0, v1) > role.fast_factor * role.relay_speed_m_s:
        fast = 0 if v0 > v1 else 1
    f = chain_spacing(float(np.linalg.norm(p1 - p0)), n,
                      hop_max_m=role.hop_margin * role.range_m, fast_end=fast)
    return p0 + f[:, None] * (p1 - p0)


def bridge_goal(role: BridgeRole, now_s: float, known: Mapping[str, Known]) -> FloatArray:
    """The bridge vehicle's goal point [m] (chain rule, else the local midpoint rule).

    Args:
        role: the vehicle's :class:`BridgeRole`.
        now_s: mission time [s].
        known: teammate id -> what this vehicle knows of it (missing: never
            heard); merged with ``role.board``, the newest counting.
    """
    known = merge_known(known, role.board)
    lb, ub = np.asarray(role.lb_m), np.asarray(role.ub_m)
    if role.chain:
        return np.clip(chain_targets(role, now_s, known)[role.chain_index - 1], lb, ub)
    pts = [anchor(known.get(vid), role.starts_m[i], now_s, sensor=vid in role.sensors,
                  max_extrapolation_s=role.max_extrapolation_s)
           for i, vid in enumerate(role.connect)]
    mid = 0.5 * (pts[0] + pts[1])
    return np.clip(mid, lb, ub)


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
