"""Waypoint following term, thesis sec. 4.5.3, eq. (4.6): ``q1 J1``.

``J1 = sum_v sum_{k=0..N} d_{v w_v}^k`` -- the linearized distance (2.32)/(2.33)
of every vehicle of the subsystem to *its own* current designed waypoint
``w_v`` (no cooperation needed: each vehicle follows its own sequence). Vehicles
without a waypoint (none designed yet, or a teammate that did not share one)
contribute nothing.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from agents.control.distance import add_distance
from agents.control.problem import SubsystemProblem

IntArray = NDArray[np.int64]
TERM = "waypoints"


def add_waypoints(
    problem: SubsystemProblem,
    waypoints_m: Sequence[ArrayLike | None],
    *,
    weight: float = 2.0,
) -> list[IntArray | None]:
    """Add ``q1 * sum_k d(p_v^k, w_v)`` for every vehicle with a waypoint.

    Args:
        problem: the subsystem problem.
        waypoints_m: per vehicle (same order as ``problem.vehicles``) its
            current waypoint [m] (shape ``(dim,)``) or ``None``.
        weight: q1, the weight of J1.

    Returns:
        Per vehicle the distance columns, shape ``(N + 1,)``, or ``None``.
    """
    vehicles = problem.vehicles
    if len(waypoints_m) != len(vehicles):
        raise ValueError(f"{len(waypoints_m)} waypoints for {len(vehicles)} vehicles")
    if weight < 0:
        raise ValueError(f"weight must be >= 0, got {weight}")
    out: list[IntArray | None] = []
    for veh, wp in zip(vehicles, waypoints_m):
        if wp is None:
            out.append(None)
            continue
        w = np.asarray(wp, dtype=float).ravel()
        if w.size != veh.dim or not np.all(np.isfinite(w)):
            raise ValueError(f"waypoint must be {veh.dim} finite coordinates, got {w}")
        d = add_distance(problem.milp, veh.pos, w, n_d=problem.n_d)
        problem.add_objective(TERM, d, weight)
        if veh.kind == "fixed_wing" and veh.dim == 3:
            # not in (4.6): the waypoint's altitude, priced on its own (see
            # docs/numerics.md "Fixed-wing safety envelope"); far from the
            # waypoint the linearized distance is nearly flat in z
            t = problem.milp.add_abs(veh.pos[1:, 2][:, None], 1.0, const=-w[2])
            problem.add_objective(TERM, t, weight)
        out.append(d)
    problem.record(TERM, "dist", out)
    return out
