"""Soft connectivity between vehicle pairs, thesis (2.39) with d_com.

Two formulations:

* ``"binary"`` -- (2.39): per pair, step and direction a binary
  ``b_com = 0 => g_gamma . r <= d_com`` (Big-M, 2.14a), each ``b_com`` costing
  ``weight`` as in (2.42). ``b_com = 1`` marks a direction in which the pair is
  predicted out of range. (The reverse direction of the thesis' equivalence is
  omitted: ``b_com`` only relaxes the model and is penalized, so it is 0
  whenever allowed.)
* ``"slack"`` -- an exact-penalty LP alternative without binaries: ``s >= g.r -
  d_com`` for all directions, ``s >= 0``, cost ``weight * s``; penalizes how far
  (in linearized distance) a pair is beyond range.

``d_lin`` underestimates the Euclidean distance, so ``d_lin <= d_com`` allows
up to ``d_com / lower_factor`` Euclidean; ``conservative=True`` uses the radius
``d_com * lower_factor(dim, n_d)`` so a satisfied constraint implies a real link.

Directions whose bound ``g.r`` over the reachable boxes is always within range
get no variable; those always out of range add their constant penalty
(binary mode). Steps ``1..N`` by default.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal

import numpy as np

from agents.control.distance import directions, dominated_directions, lower_factor
from agents.control.problem import SubsystemProblem
from agents.control.terms.collision import PairSeparation, pair_difference

TERM = "connectivity"


def add_connectivity(
    problem: SubsystemProblem,
    *,
    d_com_m: float,
    weight: float,
    mode: Literal["binary", "slack"] = "binary",
    conservative: bool = False,
    n_d: int | None = None,
    pairs: Sequence[tuple[int, int]] | None = None,
    steps: Sequence[int] | None = None,
) -> PairSeparation:
    """Penalize vehicle pairs predicted beyond communication range ``d_com_m``.

    Args:
        problem: the subsystem problem.
        d_com_m: communication range d_com [m].
        weight: q_delta per violated direction (binary) or per metre (slack).
        mode: ``"binary"`` (2.39) or ``"slack"``.
        conservative: shrink the radius by ``lower_factor`` (see module doc).
        n_d: hyperplanes per plane (default ``problem.n_d``).
        pairs: vehicle pairs (default all).
        steps: horizon steps (default ``1..N``).

    Returns:
        A :class:`~agents.control.terms.collision.PairSeparation`; in slack mode
        ``b`` holds the slack columns and ``b_dir`` is all -1.
    """
    if d_com_m <= 0:
        raise ValueError(f"d_com_m must be > 0, got {d_com_m}")
    if mode not in ("binary", "slack"):
        raise ValueError(f"mode must be 'binary' or 'slack', got {mode!r}")
    nd = problem.n_d if n_d is None else n_d
    radius = d_com_m * (lower_factor(problem.dim, nd) if conservative else 1.0)
    prs = problem.pairs() if pairs is None else list(pairs)
    ks = np.arange(1, problem.horizon + 1) if steps is None else np.asarray(steps, np.int64)
    ng = directions(problem.dim, nd).shape[0]
    p, k = len(prs), ks.size
    b_dir = np.full((p, k, ng), -1, dtype=np.int64)
    b = np.full((p, k), -1, dtype=np.int64)
    if p == 0 or k == 0:
        res = PairSeparation(prs, ks, b_dir, b, np.ones((p, k), bool), np.zeros((p, k), bool))
        problem.record(TERM, "links", res)
        return res
    milp = problem.milp
    idx4, cof4 = pair_difference(problem, prs, ks, nd)
    w = idx4.shape[-1]
    idx = idx4.reshape(-1, w)
    cof = cof4.reshape(-1, w)
    lo, hi = milp.expr_bounds(idx, cof)
    lo = lo.reshape(p, k, ng)
    hi = hi.reshape(p, k, ng)
    need = hi > radius  # the direction can be out of range
    always_out = lo > radius
    safe = ~np.any(need, axis=2)
    unavoidable = np.any(always_out, axis=2)
    if mode == "binary":
        var = need & ~always_out
        n_b = int(var.sum())
        if n_b:
            b_dir[var] = milp.add_vars(n_b, binary=True)
            flat = var.reshape(-1)
            # b_com = 0  =>  g.r - d_com <= 0
            milp.add_implication(b_dir.reshape(-1)[flat], idx[flat], cof[flat], -radius, when=0)
            problem.add_objective(TERM, b_dir[var], np.full(n_b, float(weight)))
        n_out = int(always_out.sum())
        if n_out:
            problem.add_objective(TERM, np.empty(0, np.int64), np.empty(0),
                                  const=float(weight) * n_out)
    else:
        active = ~safe
        n_s = int(active.sum())
        if n_s:
            hi_pk = hi.max(axis=2)
            s = milp.add_vars(n_s, lb=0.0, ub=np.maximum(hi_pk[active] - radius, 0.0))
            b[active] = s
            sel3 = active[:, :, None] & need
            # only the maximum direction matters for s: drop directions beaten everywhere
            x_lo, x_hi = milp.bounds(idx4[:, :, 0, :].reshape(p * k, w))
            dom = dominated_directions(x_lo, x_hi, cof4[0, 0], np.zeros((p * k, ng)))
            sel = (sel3 & ~dom.reshape(p, k, ng)).reshape(-1)
            s_rep = np.broadcast_to(b[:, :, None], (p, k, ng)).reshape(-1)[sel]
            # g.r - s <= radius
            milp.add_rows(np.concatenate([idx[sel], s_rep[:, None]], axis=1),
                          np.concatenate([cof[sel], -np.ones((int(sel.sum()), 1))], axis=1),
                          ub=radius)
            problem.add_objective(TERM, s, np.full(n_s, float(weight)))
    res = PairSeparation(prs, ks, b_dir, b, safe, unavoidable)
    problem.record(TERM, "links", res)
    return res
