"""Primal heuristic for the checkpoint-patrol MILP (thesis 4.2-4.8).

HiGHS alone needs 110-210 ms to find its first incumbent on the Table 4.1 MILP
(N = 10, 2 vehicles), more than the control budget. This module builds a good
visit schedule cheaply, so the controller can fix the binaries, complete the
schedule with one LP and hand the result to HiGHS as a full MIP start:

1. :func:`earliest_arrivals` -- the first step at which each vehicle can be
   within a (conservative) radius of each checkpoint, from the per-step
   reachable position boxes (for a box-limited double integrator the
   reachable set of each axis is exactly the interval propagated by
   :func:`agents.control.dynamics.reachable_bounds`, and the axes are
   independent, so the reachable set is the box itself).
2. :func:`penalty_rollout` / :func:`checkpoint_cost` -- the penalty recursion
   (4.3)-(4.5) and the objective terms J3, J4 (4.7b, 4.7c) evaluated *exactly*
   for a given visit pattern.
3. :func:`plan_visits` -- enumerates, for every vehicle, "no visit" or "next
   visit to checkpoint c at its earliest arrival" (optionally followed by a
   second visit), scores every combination with the exact J3 + J4 plus a
   separable per-vehicle estimate of the distance terms, and returns the best.

Everything here is pure numpy: no solver, no clock.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

UNREACHABLE = np.iinfo(np.int64).max // 4
"""Arrival step meaning "not reachable within the horizon"."""


# ------------------------------------------------------------------ reachability
def earliest_arrivals(lo: FloatArray, hi: FloatArray, targets_m: ArrayLike,
                      radius_m: float) -> IntArray:
    """First step at which each vehicle can be within ``radius_m`` of each target.

    Args:
        lo, hi: reachable position boxes, shape ``(V, N + 1, D)``.
        targets_m: target positions, shape ``(C, D)``.
        radius_m: Euclidean radius [m].

    Returns:
        Arrival steps, shape ``(V, C)``; :data:`UNREACHABLE` where no step of the
        horizon works.
    """
    t = np.asarray(targets_m, dtype=float)
    if t.size == 0:
        return np.empty((lo.shape[0], 0), dtype=np.int64)
    gap = np.maximum(np.maximum(lo[:, :, None, :] - t[None, None], 0.0),
                     t[None, None] - hi[:, :, None, :])  # (V, K, C, D)
    ok = np.sqrt(np.sum(gap * gap, axis=-1)) <= radius_m  # (V, K, C)
    first = np.argmax(ok, axis=1)
    return np.where(ok.any(axis=1), first, UNREACHABLE).astype(np.int64)


# ---------------------------------------------------------------------- penalties
def penalty_rollout(p0: ArrayLike, growth: ArrayLike, visited: ArrayLike) -> FloatArray:
    """Penalties ``p_c^k`` of (4.3)-(4.4) for given visit patterns.

    ``p^{k+1} = s^k (p^k + dp_c)`` with ``s^k = 0`` when the checkpoint is
    visited at step ``k``: a visit resets the penalty, otherwise it grows by
    ``dp_c = priority * dp`` (4.2).

    Args:
        p0: current penalties, shape ``(C,)``.
        growth: per-step growth ``dp_c``, shape ``(C,)``.
        visited: visit indicators, shape ``(..., C, N + 1)``.

    Returns:
        Penalties ``p``, shape ``(..., C, N + 1)`` (``p[..., 0] = p0``).
    """
    vis = np.asarray(visited, dtype=bool)
    p = np.empty(vis.shape)
    p[..., 0] = np.asarray(p0, dtype=float)
    g = np.asarray(growth, dtype=float)
    for k in range(vis.shape[-1] - 1):
        p[..., k + 1] = np.where(vis[..., k], 0.0, p[..., k] + g)
    return p


def penalty_scale(p0: ArrayLike, growth: ArrayLike) -> float:
    """``p_max^0`` of (4.7b)-(4.7c), floored so the normalization never divides by 0.

    When every penalty is zero (just after a sweep), the largest growth is used
    instead, and 1 if there is none.
    """
    p = np.asarray(p0, dtype=float)
    g = np.asarray(growth, dtype=float)
    pm = float(p.max()) if p.size else 0.0
    if pm > 0.0:
        return pm
    gm = float(g.max()) if g.size else 0.0
    return gm if gm > 0.0 else 1.0


def checkpoint_cost(p: FloatArray, visited: ArrayLike, *, q3: float, q4: float,
                    p_scale: float) -> FloatArray:
    """``q3 J3 + q4 J4`` of (4.7b)-(4.7c) for penalty rollouts ``p``.

    Args:
        p: penalties from :func:`penalty_rollout`, shape ``(..., C, N + 1)``.
        visited: the visit indicators used for ``p`` (``h = s p``), same shape.
        q3, q4: weights.
        p_scale: ``p_max^0`` (see :func:`penalty_scale`).

    Returns:
        Cost, shape ``(...)``.
    """
    n_c, k1 = p.shape[-2], p.shape[-1]
    horizon = k1 - 1
    h = np.where(np.asarray(visited, dtype=bool), 0.0, p)
    j3 = h.sum(axis=(-2, -1)) / (n_c * p_scale)
    j4 = horizon / p_scale * p.max(axis=(-2, -1))
    return q3 * j3 + q4 * j4


# ------------------------------------------------------------------- assignment
@dataclass(frozen=True)
class VisitPlan:
    """A visit schedule for the vehicles of one subsystem.

    Attributes:
        visits: per vehicle, the list of ``(checkpoint, step)`` visits, in order.
        visited: whether checkpoint ``c`` is visited at step ``k`` by anyone,
            shape ``(C, N + 1)``.
        cost: the heuristic's score (exact J3/J4 plus the separable estimate).
    """

    visits: tuple[tuple[tuple[int, int], ...], ...]
    visited: BoolArray
    cost: float


def visit_options(arrival: IntArray, targets_m: FloatArray, *, horizon: int, second: bool,
                  speed_m_s: FloatArray, dt_s: float
                  ) -> list[list[tuple[tuple[int, int], ...]]]:
    """Per-vehicle candidate visit sequences: no visit, one visit at the earliest
    arrival and, if ``second``, a second visit after a straight leg at
    ``speed_m_s`` plus one step of slack (a guess that the LP confirms)."""
    n_v, n_c = arrival.shape
    out: list[list[tuple[tuple[int, int], ...]]] = []
    for v in range(n_v):
        opts: list[tuple[tuple[int, int], ...]] = [()]
        for c in range(n_c):
            k1 = int(arrival[v, c])
            if k1 > horizon:
                continue
            opts.append(((c, k1),))
            if not second:
                continue
            for c2 in range(n_c):
                if c2 == c:
                    continue
                # rest-to-rest minimum time over the straight leg, rounded up and
                # one step of slack for the turn: a guess the LP will confirm
                dist = float(np.linalg.norm(targets_m[c2] - targets_m[c]))
                k2 = k1 + 1 + math.ceil(dist / max(float(speed_m_s[v]), 1e-9) / dt_s)
                if k2 <= horizon:
                    opts.append(((c, k1), (c2, k2)))
        out.append(opts)
    return out


def plan_visits(
    arrival: IntArray,
    p0: ArrayLike,
    growth: ArrayLike,
    *,
    horizon: int,
    q3: float,
    q4: float,
    separable_cost: list[dict[tuple[tuple[int, int], ...], float]] | None = None,
    options: list[list[tuple[tuple[int, int], ...]]] | None = None,
    max_combinations: int = 20000,
) -> VisitPlan:
    """Best combination of per-vehicle visit sequences under the exact J3 + J4
    (the first of :func:`ranked_visit_plans`)."""
    return ranked_visit_plans(arrival, p0, growth, horizon=horizon, q3=q3, q4=q4,
                              separable_cost=separable_cost, options=options,
                              max_combinations=max_combinations, n_best=1)[0]


def ranked_visit_plans(
    arrival: IntArray,
    p0: ArrayLike,
    growth: ArrayLike,
    *,
    horizon: int,
    q3: float,
    q4: float,
    separable_cost: list[dict[tuple[tuple[int, int], ...], float]] | None = None,
    options: list[list[tuple[tuple[int, int], ...]]] | None = None,
    max_combinations: int = 20000,
    n_best: int = 1,
) -> list[VisitPlan]:
    """The ``n_best`` best combinations of per-vehicle visit sequences under the
    exact J3 + J4, best first (ties: first in enumeration order).

    Args:
        arrival: earliest arrival steps, shape ``(V, C)`` (:func:`earliest_arrivals`).
        p0: current penalties ``(C,)``; growth: ``dp_c`` per step ``(C,)``.
        horizon: ``N``.
        q3, q4: weights of J3 and J4.
        separable_cost: optional per-vehicle additive cost of each option (e.g.
            an estimate of the distance terms J1/J2 along the guessed path).
        options: per-vehicle candidate sequences; default: none or one visit at
            the earliest arrival.
        max_combinations: above this many combinations the vehicles are
            optimized one at a time (coordinate descent) instead of jointly
            (and only the best is returned).
        n_best: how many plans to return.

    Returns:
        Up to ``n_best`` :class:`VisitPlan`, best first.
    """
    if n_best < 1:
        raise ValueError(f"n_best must be >= 1, got {n_best}")
    n_v, n_c = arrival.shape
    k1 = horizon + 1
    if options is None:
        options = [[()] + [((c, int(arrival[v, c])),) for c in range(n_c)
                           if arrival[v, c] <= horizon] for v in range(n_v)]
    p0a = np.asarray(p0, dtype=float)
    ga = np.asarray(growth, dtype=float)
    scale = penalty_scale(p0a, ga)
    # visit mask of every option of every vehicle: (n_opt_v, C, K+1)
    masks = []
    extra = []
    for v in range(n_v):
        m = np.zeros((len(options[v]), n_c, k1), dtype=bool)
        e = np.zeros(len(options[v]))
        for j, seq in enumerate(options[v]):
            for c, k in seq:
                m[j, c, k] = True
            if separable_cost is not None:
                e[j] = separable_cost[v].get(seq, 0.0)
        masks.append(m)
        extra.append(e)

    def score(vis: BoolArray, add: FloatArray) -> FloatArray:
        p = penalty_rollout(p0a, ga, vis)
        return checkpoint_cost(p, vis, q3=q3, q4=q4, p_scale=scale) + add

    n_comb = int(np.prod([len(o) for o in options], dtype=np.int64)) if n_v else 1
    if n_c == 0 or n_v == 0:
        return [VisitPlan(tuple(() for _ in range(n_v)), np.zeros((n_c, k1), dtype=bool), 0.0)]
    if n_comb <= max_combinations:
        combos = np.array(list(itertools.product(*[range(len(o)) for o in options])),
                          dtype=np.int64)  # (n_comb, V)
        vis = np.zeros((combos.shape[0], n_c, k1), dtype=bool)
        add = np.zeros(combos.shape[0])
        for v in range(n_v):
            vis |= masks[v][combos[:, v]]
            add += extra[v][combos[:, v]]
        cost = score(vis, add)
        order = np.argsort(cost, kind="stable")[:n_best]
        return [VisitPlan(tuple(options[v][int(combos[j, v])] for v in range(n_v)), vis[j],
                          float(cost[j])) for j in order]
    # coordinate descent from "nobody visits"
    choice = np.zeros(n_v, dtype=np.int64)
    best_cost = math.inf
    for _ in range(4):
        improved = False
        for v in range(n_v):
            others = np.zeros((n_c, k1), dtype=bool)
            add0 = 0.0
            for w in range(n_v):
                if w != v:
                    others |= masks[w][choice[w]]
                    add0 += extra[w][choice[w]]
            cost = score(masks[v] | others[None], extra[v] + add0)
            j = int(np.argmin(cost))
            if cost[j] < best_cost - 1e-9:
                best_cost = float(cost[j])
                choice[v] = j
                improved = True
        if not improved:
            break
    vis = np.zeros((n_c, k1), dtype=bool)
    for v in range(n_v):
        vis |= masks[v][choice[v]]
    return [VisitPlan(tuple(options[v][int(choice[v])] for v in range(n_v)), vis, best_cost)]


def brake_path(pos0_m: ArrayLike, vel0_m_s: ArrayLike, *, horizon: int, dt_s: float,
               u_max_m_s2: float) -> FloatArray:
    """Positions ``(N + 1, D)`` of a vehicle braking as hard as allowed."""
    x = np.asarray(pos0_m, dtype=float).copy()
    v = np.asarray(vel0_m_s, dtype=float).copy()
    path = np.empty((horizon + 1, x.size))
    for k in range(horizon + 1):
        path[k] = x
        step = np.clip(-v / dt_s, -u_max_m_s2, u_max_m_s2)
        x = x + dt_s * v + 0.5 * dt_s * dt_s * step
        v = v + dt_s * step
    return path


def guess_path(brake: FloatArray, seq: tuple[tuple[int, int], ...],
               targets_m: ArrayLike) -> FloatArray:
    """A rough position path for a visit sequence (for distance estimates and
    collision-side choices): straight legs between the visited checkpoints at
    the scheduled steps, staying at the last one; without a visit the vehicle
    brakes in place (``brake`` from :func:`brake_path`).

    Returns:
        Positions, shape ``(N + 1, D)``.
    """
    if not seq:
        return brake
    t = np.asarray(targets_m, dtype=float)
    path = brake.copy()
    k_prev, p_prev = 0, brake[0]
    for c, k in seq:
        if k > k_prev:
            w = (np.arange(k_prev, k + 1) - k_prev) / (k - k_prev)
            path[k_prev:k + 1] = p_prev + w[:, None] * (t[c] - p_prev)
        else:
            path[k] = t[c]
        k_prev, p_prev = k, t[c]
    path[k_prev:] = p_prev
    return path
