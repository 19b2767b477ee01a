"""Inter-vehicle collision avoidance, hard (2.44)-(2.45) and soft (2.40)-(2.41).

For a pair ``(i, j)`` at step ``k`` with difference ``r = p_i^k - p_j^k`` and the
unit directions ``g_gamma`` of the distance linearization (2D: (2.32); 3D: the
three coordinate planes of (2.33), which for ``n_d`` divisible by 4 contain the
x, y and z axes), binaries ``b_gamma`` model

    b_gamma = 0  =>  g_gamma . r >= d_col                    (Big-M, 2.14a)
    sum_gamma b_gamma <= n_gamma - 1        (hard, 2.45)
    sum_gamma b_gamma <= n_gamma - 1 + b    (soft, 2.41; b penalized)

so at least one direction with ``b_gamma = 0`` certifies
``|r| >= g_gamma . r >= d_col``: a *sound* disjunction. As printed, (2.44) only
states ``g.r > d => b = 0``, which every ``b = 0`` satisfies, so (2.45) would be
void; the implication is used in the intended direction here. The opposite
direction of (2.40)'s equivalence is not added: ``b_gamma`` only ever relaxes
the model, so forcing it to 0 whenever allowed does not change the optimum.

The certificate is conservative: relative positions with ``d_lin(r) < d_col``
are excluded, i.e. up to ``d_col / lower_factor(dim, n_d)`` Euclidean in the
worst direction (1.08 d_col in 2D, 1.22 d_col in 3D for ``n_d = 8``).

Pruning by interval bounds of ``g.r`` over the vehicles' reachable boxes (no
change of the feasible set): a pair-step where some direction is separated for
every reachable state needs no binaries; directions that cannot reach
``d_col`` get no binary (their ``b_gamma`` would be 1), nor do directions that
another direction beats everywhere in the boxes
(:func:`~agents.control.distance.dominated_directions`). A pair-step where no
direction can reach ``d_col`` (a collision the model cannot avoid) is skipped
in hard mode -- adding it would only make the step infeasible -- and costs its
constant penalty in soft mode. Constraints apply to steps ``1..N`` (step 0 is
the measured state and cannot be changed).
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from agents.control.distance import directions, dominated_directions
from agents.control.problem import SubsystemProblem

logger = logging.getLogger(__name__)

TERM = "collision"
IntArray = NDArray[np.int64]


@dataclass(frozen=True)
class PairSeparation:
    """Binaries of a pairwise direction disjunction (collision or connectivity).

    Attributes:
        pairs: vehicle index pairs, length P.
        steps: horizon steps, shape ``(K,)``.
        b_dir: direction binaries, shape ``(P, K, n_dir)``; -1 where none was needed.
        b: per pair-step binaries (soft mode), shape ``(P, K)``; -1 where none.
        safe: ``(P, K)`` pair-steps proved separated by bounds alone.
        unavoidable: ``(P, K)`` pair-steps where the condition cannot be met.
    """

    pairs: list[tuple[int, int]]
    steps: IntArray
    b_dir: IntArray
    b: IntArray
    safe: NDArray[np.bool_]
    unavoidable: NDArray[np.bool_]


def pair_difference(
    problem: SubsystemProblem, pairs: Sequence[tuple[int, int]], steps: IntArray, n_d: int
) -> tuple[IntArray, NDArray[np.float64]]:
    """Index/coef arrays of ``g_gamma . (p_i^k - p_j^k)``: shapes ``(P, K, G, 2 dim)``."""
    g = directions(problem.dim, n_d)
    ng, dim = g.shape
    pi = np.stack([problem.vehicles[i].pos[steps] for i, _ in pairs])  # (P, K, dim)
    pj = np.stack([problem.vehicles[j].pos[steps] for _, j in pairs])
    pq = np.concatenate([pi, pj], axis=-1)  # (P, K, 2dim)
    p, k = pq.shape[:2]
    idx = np.broadcast_to(pq[:, :, None, :], (p, k, ng, 2 * dim))
    cof = np.broadcast_to(np.concatenate([g, -g], axis=1)[None, None], (p, k, ng, 2 * dim))
    return idx, cof


def add_collision_avoidance(
    problem: SubsystemProblem,
    *,
    d_col_m: float,
    mode: Literal["hard", "soft"] = "hard",
    weight: float = 0.0,
    n_d: int | None = None,
    pairs: Sequence[tuple[int, int]] | None = None,
    steps: Sequence[int] | None = None,
    prune: bool = True,
) -> PairSeparation:
    """Keep every vehicle pair at least ``d_col_m`` apart at each predicted step.

    Args:
        problem: the subsystem problem.
        d_col_m: minimum separation d_col [m].
        mode: ``"hard"`` (2.45) or ``"soft"`` (2.41, penalized with ``weight``).
        weight: q_delta, cost per pair-step in violation (soft mode).
        n_d: hyperplanes per plane (default ``problem.n_d``).
        pairs: vehicle pairs (default all).
        steps: horizon steps (default ``1..N``).
        prune: give no binary to a direction that another direction beats at
            every point of the reachable boxes (it can only certify when that
            one does too); the feasible positions are unchanged.

    Returns:
        The :class:`PairSeparation` binaries.
    """
    if d_col_m <= 0:
        raise ValueError(f"d_col_m must be > 0, got {d_col_m}")
    if mode not in ("hard", "soft"):
        raise ValueError(f"mode must be 'hard' or 'soft', got {mode!r}")
    nd = problem.n_d if n_d is None else n_d
    prs = problem.pairs() if pairs is None else list(pairs)
    ks = np.arange(1, problem.horizon + 1) if steps is None else np.asarray(steps, np.int64)
    ng = directions(problem.dim, nd).shape[0]
    p, k = len(prs), ks.size
    empty_b = np.full((p, k), -1, dtype=np.int64)
    if p == 0 or k == 0:
        res = PairSeparation(prs, ks, np.full((p, k, ng), -1, np.int64), empty_b,
                             np.zeros((p, k), bool), np.zeros((p, k), bool))
        problem.record(TERM, "separation", res)
        return res
    milp = problem.milp
    idx4, cof4 = pair_difference(problem, prs, ks, nd)
    w = idx4.shape[-1]
    idx = idx4.reshape(-1, w)
    cof = cof4.reshape(-1, w)
    lo, hi = milp.expr_bounds(idx, cof)
    lo = lo.reshape(p, k, ng)
    hi = hi.reshape(p, k, ng)
    safe = np.any(lo >= d_col_m, axis=2)
    possible = (hi >= d_col_m) & ~safe[:, :, None]
    if prune:
        # a direction beaten by another everywhere in the boxes certifies nothing more
        g_row = cof4[0, 0]
        x_lo, x_hi = milp.bounds(idx4[:, :, 0, :].reshape(p * k, w))
        dom = dominated_directions(x_lo, x_hi, g_row, np.zeros((p * k, ng)))
        possible &= ~dom.reshape(p, k, ng)
    unavoidable = ~safe & ~np.any(possible, axis=2)
    if np.any(unavoidable):
        logger.debug("collision: %d pair-steps cannot reach d_col", int(unavoidable.sum()))
    b_dir = np.full((p, k, ng), -1, dtype=np.int64)
    n_b = int(possible.sum())
    b = empty_b.copy()
    if n_b:
        b_dir[possible] = milp.add_vars(n_b, binary=True)
        flat = possible.reshape(-1)
        # b_gamma = 0  =>  d_col - g.r <= 0
        milp.add_implication(b_dir.reshape(-1)[flat], idx[flat], -cof[flat], d_col_m, when=0)
        active = np.any(possible, axis=2)  # (P, K) pair-steps needing a disjunction
        bd = b_dir[active]  # (R, G)
        msk = possible[active]
        first = bd[np.arange(bd.shape[0]), np.argmax(msk, axis=1)]
        ridx = np.where(msk, bd, first[:, None])
        rcof = msk.astype(float)
        n_gamma = msk.sum(axis=1).astype(float)
        if mode == "hard":
            milp.add_rows(ridx, rcof, ub=n_gamma - 1.0)
        else:
            b[active] = milp.add_vars(int(active.sum()), binary=True)
            sb = b[active]
            milp.add_rows(np.concatenate([ridx, sb[:, None]], axis=1),
                          np.concatenate([rcof, -np.ones((sb.size, 1))], axis=1),
                          ub=n_gamma - 1.0)
            problem.add_objective(TERM, sb, np.full(sb.size, float(weight)))
    if mode == "soft" and np.any(unavoidable):
        problem.add_objective(TERM, np.empty(0, np.int64), np.empty(0),
                              const=float(weight) * float(unavoidable.sum()))
    res = PairSeparation(prs, ks, b_dir, b, safe, unavoidable)
    problem.record(TERM, "separation", res)
    return res
