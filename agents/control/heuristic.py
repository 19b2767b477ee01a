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
4. :class:`Lookahead` / :func:`tail_cost` -- the horizon N = 10 is myopic (a
   checkpoint nobody reaches within it costs the same wherever the vehicles
   end up), so the score also charges a greedy continuation of every plan for
   ``L`` steps beyond the horizon; with it, ranked plans share the best plan's
   first checkpoints. Not part of the thesis' objective (4.8): only the MIP
   starts are ranked by it.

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

LOOKAHEAD_STEPS = 20
"""Steps ``L`` of the look-ahead beyond the horizon that :func:`visit_options`
attaches to its options (0: none)."""
LOOKAHEAD_WEIGHT = 1.0
"""Factor of the look-ahead's cost (:class:`Lookahead`)."""
LOOKAHEAD_SAME_FIRST = True
"""With a look-ahead, :func:`ranked_visit_plans` returns only plans whose
vehicles head for the same first checkpoints as the best plan."""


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


# ------------------------------------------------------------------ look-ahead
def leg_steps(targets_m: ArrayLike, speed_m_s: float, dt_s: float) -> IntArray:
    """Steps from a visit of checkpoint ``c`` to a visit of ``c'``, shape ``(C, C)``.

    Per-axis speed limits make the longest axis of the leg the one that takes
    time: ``ceil(max_i |c'_i - c_i| / (speed dt))``, at least 1 (0 on the
    diagonal). Acceleration at the ends is not modelled; the visit radius at
    both ends roughly pays for it (Table 4.1 closed loop: within about 1 step of
    the legs flown).
    """
    t = np.asarray(targets_m, dtype=float)
    if t.size == 0:
        return np.zeros((0, 0), dtype=np.int64)
    span = np.max(np.abs(t[:, None, :] - t[None, :, :]), axis=-1)
    legs = np.maximum(np.ceil(span / max(float(speed_m_s) * float(dt_s), 1e-9) - 1e-9), 1.0)
    np.fill_diagonal(legs, 0.0)
    return legs.astype(np.int64)


@dataclass(frozen=True)
class Lookahead:
    """Continuation of visit plans beyond the horizon, for scoring them.

    After its last planned visit, every vehicle goes on greedily: the next
    free vehicle flies to the checkpoint with the highest urgency -- its
    penalty at the arrival over the square root of the flight time (legs from
    :func:`leg_steps`) -- until ``steps`` steps after the horizon. The
    penalties of this continuation are charged like J3 and a per-step J4
    (see :func:`tail_cost`), so a plan that leaves the vehicles badly placed
    for the next visits scores worse than its horizon alone says.

    Attributes:
        legs: per vehicle, steps between visits, shape ``(V, C, C)``.
        steps: ``L``, steps beyond the horizon.
        weight: factor of the continuation's cost.
    """

    legs: IntArray
    steps: int = 20
    weight: float = 1.0


class VisitOptions(list[tuple[tuple[int, int], ...]]):
    """One vehicle's candidate visit sequences (a list), with the vehicle's
    legs between checkpoints (:func:`leg_steps`) for the look-ahead.

    :func:`visit_options` returns these; :func:`ranked_visit_plans` uses the
    legs when every vehicle's options carry them (and no explicit
    ``lookahead`` is given). Appending candidates keeps them.
    """

    legs: IntArray | None = None
    steps: int = 0


def tail_cost(
    p0: ArrayLike,
    growth: ArrayLike,
    visited: BoolArray,
    last_node: IntArray,
    last_step: IntArray,
    first_arrival: IntArray,
    lookahead: Lookahead,
    *,
    q3: float,
    q4: float,
    p_scale: float,
) -> FloatArray:
    """Cost of the greedy continuation of visit plans beyond the horizon.

    Args:
        p0, growth: penalties and growth ``(C,)``.
        visited: the plans' visits within the horizon, shape ``(n, C, N + 1)``.
        last_node: per plan and vehicle the last visited checkpoint, ``-1``
            for none, shape ``(n, V)``.
        last_step: the step of that visit (0 for none), shape ``(n, V)``.
        first_arrival: earliest arrival steps ``(V, C)`` of the vehicles from
            their current states (for vehicles without a planned visit;
            :data:`UNREACHABLE` beyond the horizon: such a vehicle is left out
            of the continuation).
        lookahead: legs, steps, weight.
        q3, q4, p_scale: as in :func:`checkpoint_cost`.

    Returns:
        ``weight * sum_{k=N+1}^{N+L} (q3 / (n_C p_scale) sum_c h_c^k +
        q4 / p_scale max_c p_c^k)`` per plan, shape ``(n,)``: J3 continued and
        J4 charged per step (the time integral of the maximum penalty).
    """
    vis = np.asarray(visited, dtype=bool)
    n, n_c, k1 = vis.shape
    horizon = k1 - 1
    end = horizon + int(lookahead.steps)
    if n == 0 or n_c == 0 or lookahead.steps <= 0:
        return np.zeros(n)
    p0a = np.asarray(p0, dtype=float)
    g = np.asarray(growth, dtype=float)
    legs = np.asarray(lookahead.legs, dtype=float)
    node = np.array(last_node, dtype=np.int64, copy=True)
    free = np.asarray(last_step, dtype=float).copy()
    n_v = node.shape[1]
    first = np.where(np.asarray(first_arrival) > horizon, np.inf,
                     np.asarray(first_arrival, dtype=float))
    free[(node < 0) & ~np.isfinite(first.min(axis=1, initial=np.inf))[None, :]] = np.inf
    # penalty of c at step t > ref: base + (t - ref) g (reference after the last visit)
    kk = np.arange(k1)
    last_vis = np.where(vis, kk, -1).max(axis=-1)  # (n, C)
    ref = np.where(last_vis >= 0, last_vis + 1, 0).astype(float)
    base = np.where(last_vis >= 0, 0.0, p0a[None, :])
    ext = np.zeros((n, n_c, end + 1), dtype=bool)
    ext[:, :, :k1] = vis
    rows = np.arange(n)
    cidx = np.arange(n_c)
    for _ in range(4 * n_v * max(1, lookahead.steps // 4)):
        v = np.argmin(free, axis=1)
        f = free[rows, v]
        live = f < end
        if not live.any():
            break
        nd = node[rows, v]
        # a vehicle without a planned visit starts after the horizon (the plan
        # says it visits nothing within it)
        t = np.minimum(np.where(nd[:, None] >= 0, f[:, None] + legs[v, np.maximum(nd, 0)],
                                np.maximum(first[v], horizon + 1.0)), end + 1.0)
        # urgency: the penalty at arrival per square root of the flight time
        val = (base + (t - ref) * g[None, :]) / np.sqrt(np.maximum(t - f[:, None], 1.0))
        bad = (t < ref) | (t > end) | (cidx[None, :] == nd[:, None]) | ~live[:, None]
        val = np.where(bad, -np.inf, val - 1e-6 * t)  # ties: the earlier arrival
        c = np.argmax(val, axis=1)
        ok = np.isfinite(val[rows, c])
        tc = t[rows, c]
        r_ok = rows[ok]
        c_ok = c[ok]
        t_ok = tc[ok].astype(np.int64)
        ext[r_ok, c_ok, t_ok] = True
        ref[r_ok, c_ok] = t_ok + 1.0
        base[r_ok, c_ok] = 0.0
        node[r_ok, v[ok]] = c_ok
        free[r_ok, v[ok]] = t_ok
        free[rows[~ok], v[~ok]] = np.inf
    p = penalty_rollout(p0a, g, ext)[:, :, k1:]
    h = np.where(ext[:, :, k1:], 0.0, p)
    cost = q3 / (n_c * p_scale) * h.sum(axis=(1, 2)) + q4 / p_scale * p.max(axis=1).sum(axis=1)
    return float(lookahead.weight) * cost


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
                  speed_m_s: FloatArray, dt_s: float, lookahead_steps: int | None = None
                  ) -> list[list[tuple[tuple[int, int], ...]]]:
    """Per-vehicle candidate visit sequences: no visit, one visit at the earliest
    arrival and, if ``second``, a second visit after a straight leg at
    ``speed_m_s`` plus one step of slack (a guess that the LP confirms).

    Each vehicle's list is a :class:`VisitOptions` that carries the vehicle's
    legs (:func:`leg_steps` at ``speed_m_s``) and ``lookahead_steps``
    (default :data:`LOOKAHEAD_STEPS`; 0: no look-ahead), which
    :func:`ranked_visit_plans` then uses."""
    steps = LOOKAHEAD_STEPS if lookahead_steps is None else int(lookahead_steps)
    n_v, n_c = arrival.shape
    out: list[list[tuple[tuple[int, int], ...]]] = []
    for v in range(n_v):
        opts = VisitOptions([()])
        if steps > 0:
            opts.legs = leg_steps(targets_m, float(speed_m_s[v]), dt_s)
            opts.steps = steps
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
    lookahead: Lookahead | None = None,
) -> VisitPlan:
    """Best combination of per-vehicle visit sequences under the exact J3 + J4
    (the first of :func:`ranked_visit_plans`)."""
    return ranked_visit_plans(arrival, p0, growth, horizon=horizon, q3=q3, q4=q4,
                              separable_cost=separable_cost, options=options,
                              max_combinations=max_combinations, n_best=1,
                              lookahead=lookahead)[0]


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
    lookahead: Lookahead | None = None,
    lookahead_plans: int = 256,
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
        lookahead: continuation beyond the horizon added to the score
            (:func:`tail_cost`); default: from the options' legs when every
            vehicle's options are :class:`VisitOptions` that carry them, else none.
        lookahead_plans: with more combinations than this, the continuation
            is only scored for this many best by the horizon score.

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
    # visit mask of every option of every vehicle: (n_opt_v, C, K+1); an
    # arrival at step 0 is no choice (the vehicle is there now): every plan has it
    now = np.zeros((n_c, k1), dtype=bool)
    if n_v:
        now[:, 0] = np.any(arrival <= 0, axis=0)
    masks = []
    extra = []
    for v in range(n_v):
        m = np.zeros((len(options[v]), n_c, k1), dtype=bool)
        m[:, :, :] = now[None]
        e = np.zeros(len(options[v]))
        for j, seq in enumerate(options[v]):
            for c, k in seq:
                m[j, c, k] = True
            if separable_cost is not None:
                e[j] = separable_cost[v].get(seq, 0.0)
        masks.append(m)
        extra.append(e)

    if lookahead is None and options and all(
            isinstance(o, VisitOptions) and o.legs is not None for o in options):
        lookahead = Lookahead(np.stack([np.asarray(o.legs) for o in options]),  # type: ignore[attr-defined]
                              steps=min(o.steps for o in options),  # type: ignore[attr-defined]
                              weight=LOOKAHEAD_WEIGHT)
    # last visit (checkpoint, step) of every option: where the continuation starts
    last_c = [np.array([seq[-1][0] if seq else -1 for seq in options[v]], dtype=np.int64)
              for v in range(n_v)]
    last_k = [np.array([seq[-1][1] if seq else 0 for seq in options[v]], dtype=np.int64)
              for v in range(n_v)]
    first_c = [np.array([seq[0][0] if seq else -1 for seq in options[v]], dtype=np.int64)
               for v in range(n_v)]

    def score(vis: BoolArray, add: FloatArray) -> FloatArray:
        p = penalty_rollout(p0a, ga, vis)
        return checkpoint_cost(p, vis, q3=q3, q4=q4, p_scale=scale) + add

    def tail(vis: BoolArray, node: IntArray, step: IntArray) -> FloatArray:
        assert lookahead is not None
        return tail_cost(p0a, ga, vis, node, step, arrival, lookahead, q3=q3, q4=q4,
                         p_scale=scale)

    n_comb = int(np.prod([len(o) for o in options], dtype=np.int64)) if n_v else 1
    if n_c == 0 or n_v == 0:
        return [VisitPlan(tuple(() for _ in range(n_v)), np.zeros((n_c, k1), dtype=bool), 0.0)]
    if n_comb <= max_combinations:
        combos = np.array(list(itertools.product(*[range(len(o)) for o in options])),
                          dtype=np.int64)  # (n_comb, V)
        vis = np.broadcast_to(now, (combos.shape[0], n_c, k1)).copy()
        add = np.zeros(combos.shape[0])
        for v in range(n_v):
            vis |= masks[v][combos[:, v]]
            add += extra[v][combos[:, v]]
        cost = score(vis, add)
        if lookahead is not None:
            sel = (np.arange(cost.size) if cost.size <= lookahead_plans
                   else np.sort(np.argsort(cost, kind="stable")[:lookahead_plans]))
            node = np.stack([last_c[v][combos[sel, v]] for v in range(n_v)], axis=1)
            step = np.stack([last_k[v][combos[sel, v]] for v in range(n_v)], axis=1)
            full = np.full(cost.size, np.inf)
            full[sel] = cost[sel] + tail(vis[sel], node, step)
            cost = full
        order = np.argsort(cost, kind="stable")
        order = order[np.isfinite(cost[order])]
        if lookahead is not None and LOOKAHEAD_SAME_FIRST and order.size:
            # the look-ahead decides where the vehicles go next; the candidates
            # (compared later by the MILP's own objective) only vary the rest
            firsts = np.stack([first_c[v][combos[order, v]] for v in range(n_v)], axis=1)
            order = order[np.all(firsts == firsts[0], axis=1)]
        order = order[:n_best]
        return [VisitPlan(tuple(options[v][int(combos[j, v])] for v in range(n_v)), vis[j],
                          float(cost[j])) for j in order]
    # coordinate descent from "nobody visits"
    choice = np.zeros(n_v, dtype=np.int64)
    best_cost = math.inf
    for _ in range(4):
        improved = False
        for v in range(n_v):
            others = now.copy()
            add0 = 0.0
            for w in range(n_v):
                if w != v:
                    others |= masks[w][choice[w]]
                    add0 += extra[w][choice[w]]
            vis_v = masks[v] | others[None]
            cost = score(vis_v, extra[v] + add0)
            if lookahead is not None:
                node = np.stack([last_c[w] if w == v else np.full(len(options[v]),
                                                                   last_c[w][choice[w]])
                                 for w in range(n_v)], axis=1)
                step = np.stack([last_k[w] if w == v else np.full(len(options[v]),
                                                                   last_k[w][choice[w]])
                                 for w in range(n_v)], axis=1)
                cost = cost + tail(vis_v, node, step)
            j = int(np.argmin(cost))
            if cost[j] < best_cost - 1e-9:
                best_cost = float(cost[j])
                choice[v] = j
                improved = True
        if not improved:
            break
    vis = now.copy()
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
