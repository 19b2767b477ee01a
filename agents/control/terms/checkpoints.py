"""Checkpoint patrol term, thesis sec. 4.5.3, eqs. (4.2)-(4.8) (J2, J3, J4).

Every active checkpoint ``c`` carries a penalty ``p_c`` that grows by
``dp_c = priority_c * dp`` per step (4.2) while it is not visited and is reset
by a visit. Over the horizon ``k = 0..N`` the MILP has

* ``d_vc^k``: linearized distance (2.33) of vehicle ``v`` to checkpoint ``c``;
* ``b_vc^k`` (binary): ``b = 1 => d_vc^k <= r`` -- vehicle ``v`` visits ``c``
  (the analogue of (2.35));
* ``s_c^k``: ``s = 0`` when some vehicle visits ``c`` (2.36):
  ``s_c^k >= 1 - sum_v b_vc^k``;
* ``h_c^k = s_c^k p_c^k`` (4.3) through ``h >= p - M (1 - s)``, ``h >= 0``;
* ``p_c^{k+1} = h_c^k + s_c^k dp_c`` (4.4), ``p_c^0`` = the current penalty;
* ``p_m >= p_c^k`` (4.5);

and adds ``q2 J2 + q3 J3 + q4 J4`` (4.7a-c) to the objective.

Two optimum-preserving simplifications make the model smaller than a literal
transcription: the objective increases with every ``h``, ``p`` and ``s``, so
only the lower-bounding halves of the equivalences (2.36) and the product
(4.3) are needed, and ``s`` may be continuous in ``[0, 1]`` (at an optimum
``s = max(0, 1 - sum_v b)`` is integral). Only the ``b`` are binary.

Visit radius. The model counts a visit on the *linearized* distance, which in
3-D with ``n_d = 8`` underestimates the Euclidean one by up to 18.4 % (factor
``sqrt(2/3)`` along the space diagonal, :func:`agents.control.distance.lower_factor`).
A plan "visiting" at ``d_lin = d_check`` could therefore be 6.1 m away and the
plant would never reach the checkpoint. The term uses the conservative radius
``r = lower_factor * (d_check - margin)``, so every planned visit is within
``d_check - margin`` in the Euclidean sense; the margin absorbs plant noise.
The current instant ``k = 0`` is the exception: the position there is known
exactly, so ``b_vc^0`` is fixed to the plant's rule (1 within ``d_check``
Euclidean, else 0; :attr:`CheckpointVars.now`). Before, a vehicle 4-5 m from a
checkpoint -- a visit for the plant -- was "not there yet" for the model, which
then planned the same checkpoint again one step later and held the vehicle at it.

Checkpoints flagged ``done`` (local concentration below ``c_max``, sec. 4.5.1)
are left out of the model entirely.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from agents.control.distance import add_distance, lower_factor
from agents.control.heuristic import penalty_scale
from agents.control.problem import SubsystemProblem

TERM_DISTANCE = "checkpoint_distance"
"""Objective term name of q2 J2 (4.7a)."""
TERM_PENALTY = "checkpoint_penalty"
"""Objective term name of q3 J3 (4.7b)."""
TERM_MAX = "checkpoint_max_penalty"
"""Objective term name of q4 J4 (4.7c)."""

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]


@dataclass(frozen=True)
class Checkpoints:
    """Checkpoints as one vehicle knows them.

    Attributes:
        positions_m: positions [m], shape ``(C, dim)`` (local ENU).
        penalties: current penalties ``p_c`` (dimensionless), shape ``(C,)``.
        priorities: growth factors (``dp_c = priority * dp``, 4.2), shape ``(C,)``.
        done: ``True`` for checkpoints whose local concentration estimate is
            below ``c_max`` -- they need no more visits, shape ``(C,)``.
    """

    positions_m: FloatArray
    penalties: FloatArray
    priorities: FloatArray
    done: BoolArray

    @classmethod
    def make(cls, positions_m: ArrayLike, penalties: ArrayLike, *,
             priorities: ArrayLike | None = None, done: ArrayLike | None = None) -> Checkpoints:
        """Validate and build; ``priorities`` default to 1, ``done`` to False."""
        pos = np.atleast_2d(np.asarray(positions_m, dtype=float))
        if pos.size == 0:
            pos = pos.reshape(0, 3)
        n = pos.shape[0]
        pen = np.broadcast_to(np.asarray(penalties, dtype=float), (n,)).copy()
        pri = (np.ones(n) if priorities is None
               else np.broadcast_to(np.asarray(priorities, dtype=float), (n,)).copy())
        dn = (np.zeros(n, dtype=bool) if done is None
              else np.broadcast_to(np.asarray(done, dtype=bool), (n,)).copy())
        if not (np.all(np.isfinite(pos)) and np.all(np.isfinite(pen)) and np.all(np.isfinite(pri))):
            raise ValueError("checkpoint positions, penalties and priorities must be finite")
        if np.any(pen < 0) or np.any(pri < 0):
            raise ValueError("checkpoint penalties and priorities must be >= 0")
        return cls(pos, pen, pri, dn)

    @property
    def count(self) -> int:
        """Number of checkpoints (done or not)."""
        return int(self.positions_m.shape[0])

    @property
    def active(self) -> IntArray:
        """Indices of the checkpoints that still need visits."""
        return np.flatnonzero(~self.done).astype(np.int64)


def mark_done(concentration: ArrayLike, *, c_max: float) -> BoolArray:
    """``done`` flags of sec. 4.5.1: local concentration estimate below ``c_max``."""
    return np.asarray(concentration, dtype=float) < float(c_max)


def advance_penalties(penalties: ArrayLike, visited: ArrayLike, *, growth: ArrayLike) -> FloatArray:
    """One step of the penalty bookkeeping (4.2): reset if visited, else grow.

    This is the plant-side rule that the model's (4.3)-(4.4) predict:
    ``p(t + dt) = 0`` if checkpoint ``c`` was visited at ``t``, else
    ``p(t) + dp_c``.
    """
    p = np.asarray(penalties, dtype=float)
    return np.where(np.asarray(visited, dtype=bool), 0.0, p + np.asarray(growth, dtype=float))


def visit_radius_m(d_check_m: float, *, dim: int, n_d: int, margin_m: float = 0.0) -> float:
    """Model radius on the linearized distance whose visits are Euclidean ones.

    ``d_lin <= lower_factor * (d_check - margin)`` implies a Euclidean distance
    of at most ``d_check - margin``.
    """
    if not d_check_m > margin_m >= 0.0:
        raise ValueError(f"need d_check_m > margin_m >= 0, got {d_check_m}, {margin_m}")
    return lower_factor(dim, n_d) * (d_check_m - margin_m)


@dataclass(frozen=True)
class CheckpointVars:
    """Columns of the checkpoint term.

    Attributes:
        active: indices (into the input :class:`Checkpoints`) of the modelled
            checkpoints; the arrays below are over these ``Ca`` checkpoints.
        dist: ``d_vc^k``, shape ``(V, Ca, N + 1)``.
        visit: binaries ``b_vc^k``, shape ``(V, Ca, N + 1)``.
        unvisited: ``s_c^k`` (continuous, integral at optima), shape ``(Ca, N + 1)``.
        held: ``h_c^k``, shape ``(Ca, N + 1)``.
        penalty: ``p_c^k``, shape ``(Ca, N + 1)``; ``k = 0`` fixed to the input.
        p_max: the column ``p_m``.
        radius_m: visit radius used on the linearized distance [m].
        growth: ``dp_c`` per active checkpoint, shape ``(Ca,)``.
        p_scale: ``p_max^0`` used in the normalization of (4.7b)-(4.7c).
        now: vehicle ``v`` is within ``d_check`` (Euclidean) of checkpoint ``c``
            at the current instant: ``b_vc^0`` is fixed to 1, shape ``(V, Ca)``
            (conservative model only; all ``False`` in the literal one).
    """

    active: IntArray
    dist: IntArray
    visit: IntArray
    unvisited: IntArray
    held: IntArray
    penalty: IntArray
    p_max: int
    radius_m: float
    growth: FloatArray
    p_scale: float
    now: BoolArray = field(default_factory=lambda: np.zeros((0, 0), dtype=bool))


def add_checkpoints(
    problem: SubsystemProblem,
    checkpoints: Checkpoints,
    *,
    d_check_m: float,
    delta_p: float = 1.0,
    q2: float = 1.0,
    q3: float = 2000.0,
    q4: float = 2000.0,
    margin_m: float = 0.0,
    conservative: bool = True,
) -> CheckpointVars | None:
    """Add the patrol model (4.2)-(4.5) and ``q2 J2 + q3 J3 + q4 J4`` (4.7, 4.8).

    The columns are recorded as ``problem.terms[TERM_PENALTY].data["vars"]``.

    Args:
        problem: the subsystem problem (all its vehicles count for visits).
        checkpoints: positions, penalties, priorities, done flags.
        d_check_m: measurement range [m]: a visit is within this distance.
        delta_p: penalty increase per step ``dp`` (scaled by each priority).
        q2, q3, q4: weights of J2, J3, J4 (4.8).
        margin_m: safety margin [m] subtracted from ``d_check_m`` (plant noise).
        conservative: scale the radius by the linearization's worst-case factor
            so that planned visits are Euclidean visits (keep it on; ``False``
            reproduces the literal model, for comparison).

    Returns:
        The term's columns, or ``None`` when no checkpoint is active.
    """
    milp = problem.milp
    vehicles = problem.vehicles
    n_d = problem.n_d
    active = checkpoints.active
    n_c = int(active.size)
    if n_c == 0:
        return None
    horizon = problem.horizon
    dim = problem.dim
    pos_c = checkpoints.positions_m[active]
    if pos_c.shape[1] != dim:
        raise ValueError(f"checkpoint positions have dim {pos_c.shape[1]}, vehicles {dim}")
    p0 = checkpoints.penalties[active]
    growth = float(delta_p) * checkpoints.priorities[active]
    scale = penalty_scale(p0, growth)
    radius = (visit_radius_m(d_check_m, dim=dim, n_d=n_d, margin_m=margin_m) if conservative
              else d_check_m - margin_m)
    n_v = len(vehicles)
    k1 = horizon + 1

    # J2 (4.7a): q2 / n_C * sum_v sum_c sum_k d_vc^k
    # one vectorized call for every (vehicle, checkpoint, step)
    pos_all = np.stack([veh.pos for veh in vehicles])  # (V, K, dim)
    pos_rep = np.broadcast_to(pos_all[:, None], (n_v, n_c, k1, dim)).reshape(-1, dim)
    tgt_rep = np.broadcast_to(pos_c[None, :, None], (n_v, n_c, k1, dim)).reshape(-1, dim)
    dist = add_distance(milp, pos_rep, tgt_rep, n_d=n_d).reshape(n_v, n_c, k1)
    problem.add_objective(TERM_DISTANCE, dist, q2 / n_c)

    # b_vc^k = 1 => d_vc^k <= r ; impossible visits (d's lower bound above r) fixed to 0
    d_lb, _ = milp.bounds(dist)
    possible = d_lb <= radius
    vis_lb = np.zeros((n_v, n_c, k1))
    # k = 0 is the current instant: a vehicle's position there is known exactly,
    # so its visits are the plant's (Euclidean distance <= d_check): fixed to 1
    # within d_check, to 0 beyond; no linearization, no margin
    now = np.zeros((n_v, n_c), dtype=bool)
    exact0 = np.zeros(n_v, dtype=bool)
    if conservative:
        lo0, hi0 = milp.bounds(pos_all[:, 0])
        exact0 = np.all(lo0 == hi0, axis=1)
        d0 = np.linalg.norm(lo0[:, None, :] - pos_c[None], axis=-1)
        now = exact0[:, None] & (d0 <= d_check_m)
        possible[exact0, :, 0] = now[exact0]
        vis_lb[:, :, 0] = now
    visit = milp.add_vars((n_v, n_c, k1), lb=vis_lb, ub=possible.astype(float), binary=True)
    implied = possible.copy()
    implied[exact0, :, 0] = False
    if np.any(implied):
        milp.add_implication(visit[implied], dist[implied][:, None], 1.0, const=-radius)

    # penalties: p^0 fixed; p^{k+1} <= p^0 + (k+1) dp_c bounds every later value
    kk = np.arange(k1)
    p_ub = p0[:, None] + growth[:, None] * kk[None, :]
    p_lb = np.zeros((n_c, k1))
    p_lb[:, 0] = p0
    penalty = milp.add_vars((n_c, k1), lb=p_lb, ub=p_ub)
    unvisited = milp.add_vars((n_c, k1), lb=0.0, ub=1.0)
    held = milp.add_vars((n_c, k1), lb=0.0, ub=p_ub)
    problem.add_objective(TERM_PENALTY, held, q3 / (n_c * scale))

    # s_c^k + sum_v b_vc^k >= 1
    s_idx = np.concatenate([unvisited[:, :, None], visit.transpose(1, 2, 0)], axis=2)
    milp.add_rows(s_idx.reshape(n_c * k1, n_v + 1), 1.0, lb=1.0)
    # h >= p - M (1 - s)  <=>  h - p - M s >= -M, M = ub(p)
    big = p_ub.ravel()
    hps = np.stack([held.ravel(), penalty.ravel(), unvisited.ravel()], axis=1)
    milp.add_rows(hps, np.stack([np.ones_like(big), -np.ones_like(big), -big], axis=1), lb=-big)
    # p^{k+1} = h^k + dp_c s^k
    rows = np.stack([penalty[:, 1:].ravel(), held[:, :-1].ravel(), unvisited[:, :-1].ravel()],
                    axis=1)
    g = np.repeat(growth, horizon)
    milp.add_rows(rows, np.stack([np.ones_like(g), -np.ones_like(g), -g], axis=1),
                  lb=0.0, ub=0.0)
    # p_m >= p_c^k, cost q4 N / p_max^0 (4.7c)
    p_max = milp.add_var(lb=float(p0.max()), ub=float(p_ub.max()))
    problem.add_objective(TERM_MAX, np.array([p_max]), q4 * horizon / scale)
    pk = penalty[:, 1:].ravel()
    milp.add_rows(np.stack([np.full(pk.size, p_max), pk], axis=1), np.array([1.0, -1.0]),
                  lb=0.0)
    out = CheckpointVars(active=active, dist=dist, visit=visit, unvisited=unvisited,
                         held=held, penalty=penalty, p_max=p_max, radius_m=float(radius),
                         growth=growth, p_scale=scale, now=now)
    problem.record(TERM_PENALTY, "vars", out)
    return out
