"""Control-effort term: ``q_u sum_k |u^k|_1`` (thesis 2.38, 2.42, 2.46)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from agents.control.problem import SubsystemProblem

TERM = "effort"


def add_effort(
    problem: SubsystemProblem,
    *,
    weight: float,
    vehicles: Sequence[int] | None = None,
) -> NDArray[np.int64]:
    """Penalize the L1 norm of every control input over the horizon.

    Args:
        problem: the subsystem problem.
        weight: q_u, cost per unit of |u| (per step and axis).
        vehicles: which vehicles (indices into ``problem.vehicles``); all by default.

    Returns:
        The auxiliary columns ``t >= |u|`` (empty for inputs that cannot change sign).
    """
    if weight < 0:
        raise ValueError(f"weight must be >= 0, got {weight}")
    sel = range(problem.num_vehicles) if vehicles is None else vehicles
    cols = np.concatenate([problem.vehicles[v].effort.ravel() for v in sel])
    milp = problem.milp
    lo, hi = milp.bounds(cols)
    free = (lo < 0) & (hi > 0)
    direct = cols[~free]
    if direct.size:
        sign = np.where(lo[~free] >= 0, 1.0, -1.0)
        problem.add_objective(TERM, direct, weight * sign)
    t = milp.add_abs(cols[free][:, None], 1.0) if np.any(free) else np.empty(0, np.int64)
    if t.size:
        problem.add_objective(TERM, t, np.full(t.size, float(weight)))
    problem.record(TERM, "aux", t)
    return t
