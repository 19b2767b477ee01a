"""Cooperative target observation (CMOMMT, thesis 2.35-2.38) and goal-point visiting.

For vehicles ``r`` and targets ``t`` (moving, with a predicted trajectory, or
fixed goal points) at steps ``k``:

* ``d_rt^k`` -- linearized distance (2.32)/(2.33) between vehicle and target;
* ``b_rt^k = 1 => d_rt^k <= R`` (2.35): vehicle ``r`` observes (occupies) ``t``;
* ``s_t^k = 0 <=> sum_r b_rt^k >= 1`` (2.36): ``s_t = 1`` marks an unobserved
  target, as rows ``s_t + sum_r b_rt >= 1`` and ``s_t + b_rt <= 1``;
* ``h_rt^k = s_t^k d_rt^k`` (2.37): the distance to a target nobody observes;
* objective (2.38): ``q_delta sum s_t^k + q_z sum h_rt^k`` (the control effort
  ``q_u |u|`` is :func:`agents.control.terms.effort.add_effort`).

``h`` appears only in the objective with ``q_z >= 0``, so only the lower half of
the product (2.18) is needed: ``h >= d - M (1 - s)``, ``h >= 0`` with ``M`` the
upper bound of ``d``; at the optimum ``h = s d``. Likewise ``d`` only needs its
hyperplane rows ``d >= g_i . (p - t)``: it is pushed down by ``h`` (when
``s = 1``) or by the observation test (when ``b = 1``).

The linearization underestimates the Euclidean distance by up to the factor
``cos(pi/n_d)`` (2D), so a plan that "observes" at ``d_lin <= R`` may be at
``R / cos(pi/n_d)`` in reality. With ``conservative=True`` (default) the test
uses ``R cos(pi/n_d)`` (:func:`~agents.control.distance.conservative_radius`),
so every planned observation is a real one; ``False`` is the thesis' model.

Goal points (:func:`add_goal_points`) are the same logic with fixed targets:
cooperative occupation of goal positions, e.g. the quadrotor communication
bridge of sec. 4.6.2 ("modeled in the same way as for the target observation
scenario"); with an explicit assignment each vehicle simply minimizes its
distance to its own goal, the N-boundary tracking cost ``q_z sum d_vs`` of (2.42).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from agents.control.distance import add_distance, conservative_radius
from agents.control.problem import SubsystemProblem

IntArray = NDArray[np.int64]
FloatArray = NDArray[np.float64]

TERM_UNOBSERVED = "targets.unobserved"
TERM_DISTANCE = "targets.distance"
TERM_GOALS = "goals.distance"

__all__ = [
    "TargetVars",
    "add_target_observation",
    "add_goal_points",
    "predict_constant_velocity",
    "TERM_UNOBSERVED",
    "TERM_DISTANCE",
    "TERM_GOALS",
]


@dataclass(frozen=True)
class TargetVars:
    """Columns of the observation logic.

    Attributes:
        vehicles: indices (into ``problem.vehicles``) of the observing vehicles.
        steps: the prediction steps ``k`` covered, shape ``(K,)``.
        radius_m: the radius used in the MILP test (after the conservative
            shrink, if any) [m].
        d: ``(R, T, K)`` linearized distances.
        b: ``(R, T, K)`` observation binaries (2.35).
        s: ``(T, K)`` unobserved binaries (2.36).
        h: ``(R, T, K)`` distances to unobserved targets (2.37).
    """

    vehicles: tuple[int, ...]
    steps: IntArray
    radius_m: float
    d: IntArray
    b: IntArray
    s: IntArray
    h: IntArray

    def observed(self, x: ArrayLike) -> NDArray[np.bool_]:
        """``(T, K)``: whether each target is planned to be observed (``s = 0``)."""
        return np.asarray(x, dtype=float)[self.s] < 0.5


def predict_constant_velocity(
    pos_m: ArrayLike, vel_m_s: ArrayLike, *, horizon: int, dt_s: float
) -> FloatArray:
    """Target trajectories ``p + k dt v``, ``k = 0..N``: shape ``(T, N+1, dim)``."""
    p = np.atleast_2d(np.asarray(pos_m, dtype=float))
    v = np.broadcast_to(np.asarray(vel_m_s, dtype=float), p.shape)
    k = np.arange(horizon + 1, dtype=float)
    return p[:, None, :] + k[None, :, None] * dt_s * v[:, None, :]


def _trajectories(targets_m: ArrayLike, horizon: int) -> FloatArray:
    tr = np.asarray(targets_m, dtype=float)
    if tr.ndim == 2:  # fixed points
        tr = np.broadcast_to(tr[:, None, :], (tr.shape[0], horizon + 1, tr.shape[1]))
    if tr.ndim != 3 or tr.shape[1] != horizon + 1:
        raise ValueError(
            f"targets must have shape (T, dim) or (T, N+1, dim) with N={horizon}, got {tr.shape}"
        )
    if not np.all(np.isfinite(tr)):
        raise ValueError("target positions must be finite")
    return tr


def _coverage(
    problem: SubsystemProblem,
    traj: FloatArray,
    *,
    radius_m: float,
    weight_unobserved: float,
    weight_distance: float,
    conservative: bool,
    vehicles: Sequence[int] | None,
    first_step: int,
    term_unobserved: str,
    term_distance: str,
) -> TargetVars:
    if not (np.isfinite(radius_m) and radius_m > 0):
        raise ValueError(f"radius_m must be > 0, got {radius_m}")
    if weight_unobserved < 0 or weight_distance < 0:
        raise ValueError("weights must be >= 0")
    n = problem.horizon
    if not 0 <= first_step <= n:
        raise ValueError(f"first_step must be in [0, {n}], got {first_step}")
    sel = tuple(range(problem.num_vehicles) if vehicles is None else vehicles)
    if len(sel) == 0:
        raise ValueError("need at least one observing vehicle")
    steps = np.arange(first_step, n + 1, dtype=np.int64)
    n_t, n_r, n_k = traj.shape[0], len(sel), steps.size
    tdim = traj.shape[2]
    if tdim not in (2, problem.dim):
        raise ValueError(f"targets must be 2D or {problem.dim}D, got {tdim}D")
    r_test = conservative_radius(radius_m, dim=tdim, n_d=problem.n_d) if conservative else radius_m
    milp = problem.milp
    empty = np.empty((n_r, n_t, n_k), dtype=np.int64)
    if n_t == 0:
        return TargetVars(sel, steps, r_test, empty, empty, np.empty((0, n_k), np.int64), empty)

    # One vectorized distance block for all (vehicle, target, step) triples.
    pos = np.stack([problem.vehicles[v].pos[steps][:, :tdim] for v in sel])  # (R, K, dim)
    pos_all = np.broadcast_to(pos[:, None], (n_r, n_t, n_k, tdim)).reshape(-1, tdim)
    tgt_all = np.broadcast_to(traj[None][:, :, steps], (n_r, n_t, n_k, tdim)).reshape(-1, tdim)
    d = add_distance(milp, pos_all, tgt_all, n_d=problem.n_d).reshape(n_r, n_t, n_k)
    d_lb, d_ub = milp.bounds(d)
    # A target farther than the test radius at every reachable point can't be observed.
    b = milp.add_vars((n_r, n_t, n_k), binary=True, ub=(d_lb <= r_test).astype(float))
    reach = d_lb.ravel() <= r_test
    if np.any(reach):  # (2.35) b = 1 => d - R <= 0
        milp.add_implication(b.ravel()[reach], d.ravel()[reach][:, None], 1.0, const=-r_test)
    s = milp.add_vars((n_t, n_k), binary=True)
    # (2.36): s + sum_r b >= 1 and s + b_r <= 1
    bt = np.moveaxis(b, 0, -1).reshape(n_t * n_k, n_r)  # (T*K, R)
    milp.add_rows(np.concatenate([s.reshape(-1, 1), bt], axis=1), 1.0, lb=1.0)
    pair = np.stack([np.broadcast_to(s[None], b.shape).ravel(), b.ravel()], axis=1)
    milp.add_rows(pair, 1.0, ub=1.0)
    # (2.37) h >= d - M (1 - s):  h - d - M s >= -M
    big = d_ub.ravel()
    h = milp.add_vars((n_r, n_t, n_k), lb=0.0, ub=d_ub)
    s_b = np.broadcast_to(s[None], b.shape).ravel()
    milp.add_rows(
        np.stack([h.ravel(), d.ravel(), s_b], axis=1),
        np.stack([np.ones_like(big), -np.ones_like(big), -big], axis=1),
        lb=-big,
    )
    problem.add_objective(term_unobserved, s, weight_unobserved)
    problem.add_objective(term_distance, h, weight_distance)
    out = TargetVars(sel, steps, r_test, d, b, s, h)
    problem.record(term_unobserved, "vars", out)
    return out


def add_target_observation(
    problem: SubsystemProblem,
    targets_m: ArrayLike,
    *,
    radius_m: float,
    weight_unobserved: float,
    weight_distance: float,
    conservative: bool = True,
    vehicles: Sequence[int] | None = None,
    first_step: int = 0,
) -> TargetVars:
    """CMOMMT observation logic (2.35)-(2.37) and its objective part of (2.38).

    Args:
        problem: the subsystem problem.
        targets_m: predicted target positions [m], ``(T, N+1, dim)`` (see
            :func:`predict_constant_velocity`) or fixed ``(T, dim)``; ``dim`` is
            the problem's or 2 (then only the vehicles' x/y count).
        radius_m: observation range R_1 [m].
        weight_unobserved: q_delta, cost of one unobserved target per step.
        weight_distance: q_z, cost per unit distance of a vehicle to a target
            nobody observes, per step.
        conservative: shrink the test radius by ``cos(pi/n_d)`` so planned
            observations hold for the Euclidean distance (module docstring).
        vehicles: observing vehicles (indices into ``problem.vehicles``); all
            by default.
        first_step: first prediction step ``k`` with observation logic (the
            thesis sums ``k = 0..N``; step 0 is fixed by the initial state).

    Returns:
        The :class:`TargetVars`.
    """
    traj = _trajectories(targets_m, problem.horizon)
    return _coverage(
        problem, traj, radius_m=radius_m, weight_unobserved=weight_unobserved,
        weight_distance=weight_distance, conservative=conservative, vehicles=vehicles,
        first_step=first_step, term_unobserved=TERM_UNOBSERVED, term_distance=TERM_DISTANCE,
    )


def add_goal_points(
    problem: SubsystemProblem,
    goals_m: ArrayLike,
    *,
    radius_m: float,
    weight_unvisited: float = 1000.0,
    weight_distance: float = 1.0,
    assignment: Sequence[int | None] | None = None,
    vehicles: Sequence[int] | None = None,
    conservative: bool = True,
) -> TargetVars | list[IntArray | None]:
    """Vehicles reach and stay at goal points.

    Cooperative (``assignment=None``): any of ``vehicles`` may take any goal; a
    goal is "occupied" while some vehicle is within ``radius_m`` of it and
    free goals pull free vehicles (2.35-2.37 with fixed targets; the
    communication bridge of sec. 4.6.2). Assigned: vehicle ``v`` minimizes
    ``weight_distance * d(p_v^k, goal[assignment[v]])`` for ``k = 0..N`` (the
    N-boundary tracking cost of 2.42); ``None`` entries have no goal.

    Args:
        problem: the subsystem problem.
        goals_m: goal points [m], ``(G, dim)``.
        radius_m: occupation radius [m] (cooperative mode).
        weight_unvisited: q_delta, cost of a free goal per step (cooperative).
        weight_distance: q_z, cost per unit distance per step.
        assignment: per vehicle (``problem.vehicles`` order) a goal index or
            ``None``; ``None`` for cooperative assignment.
        vehicles: the vehicles taking part in the cooperative mode (all by default).
        conservative: as in :func:`add_target_observation`.

    Returns:
        :class:`TargetVars` (cooperative) or per vehicle its distance columns.
    """
    goals = np.atleast_2d(np.asarray(goals_m, dtype=float))
    if assignment is None:
        traj = _trajectories(goals, problem.horizon)
        return _coverage(
            problem, traj, radius_m=radius_m, weight_unobserved=weight_unvisited,
            weight_distance=weight_distance, conservative=conservative, vehicles=vehicles,
            first_step=0, term_unobserved="goals.unvisited", term_distance=TERM_GOALS,
        )
    if len(assignment) != problem.num_vehicles:
        raise ValueError(f"{len(assignment)} assignments for {problem.num_vehicles} vehicles")
    if weight_distance < 0:
        raise ValueError("weight_distance must be >= 0")
    out: list[IntArray | None] = []
    for veh, g in zip(problem.vehicles, assignment):
        if g is None:
            out.append(None)
            continue
        if not 0 <= g < goals.shape[0]:
            raise ValueError(f"goal index {g} out of range for {goals.shape[0]} goals")
        goal = goals[g]
        if goal.size not in (2, veh.dim):
            raise ValueError(f"goal must be 2D or {veh.dim}D, got {goal.size}D")
        d = add_distance(problem.milp, veh.pos[:, : goal.size], goal, n_d=problem.n_d)
        problem.add_objective(TERM_GOALS, d, weight_distance)
        out.append(d)
    problem.record(TERM_GOALS, "dist", out)
    return out
