"""Optimality criteria of sec. 3.3.3 on (normalized) information matrices.

All criteria are to be MINIMIZED and take the information matrix ``M``
(regularized, symmetric positive definite):

* ``"A"``: ``tr(M^-1)``;
* ``"D"``: ``log det(M^-1) = -log det M``;
* ``"E"``: ``lambda_max(M^-1) = 1 / lambda_min(M)``.

numpy versions (:func:`criterion_value`) evaluate designs exactly. The CasADi
versions (:func:`criterion_casadi`) build the NLP objective of (3.31a) from a
symbolic Cholesky factor ``M = L L^T`` unrolled for the 6x6 case (a few hundred
SX nodes, exact first and second derivatives):

* D: ``-2 sum_i log L_ii``;
* A: ``||L^-1||_F^2`` (``M^-1 = L^-T L^-1``);
* E: the largest eigenvalue is not differentiable where eigenvalues cross, so
  the NLP uses the Kiefer Phi_p surrogate ``(tr M^-p)^(1/p)`` with p = 16
  (:data:`E_POWER`), evaluated stably as
  ``log t + log(tr((M^-1 / t)^p)) / p``, ``t = tr M^-1`` (returned on a log scale;
  minimizing the log is equivalent). It bounds
  ``lambda_max <= Phi_p <= 6^(1/p) lambda_max`` (within 12%), and its minimizer
  approaches the E-optimal design as p grows.
"""

from __future__ import annotations

from typing import Any, Literal

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

Criterion = Literal["A", "D", "E"]
CRITERIA: tuple[str, ...] = ("A", "D", "E")
E_POWER = 16
"""Exponent p of the Kiefer surrogate of the E-criterion (a power of two)."""


def check_criterion(criterion: str) -> Criterion:
    """Return ``criterion`` if it is one of A/D/E, else raise ValueError."""
    if criterion not in CRITERIA:
        raise ValueError(f"criterion must be one of {list(CRITERIA)}, got {criterion!r}")
    return criterion  # type: ignore[return-value]


def _matrix(m: ArrayLike) -> np.ndarray:
    arr = np.asarray(m, dtype=float)
    if arr.ndim < 2 or arr.shape[-1] != arr.shape[-2]:
        raise ValueError(f"information matrix must be square, got shape {arr.shape}")
    return arr


def log_det(m: ArrayLike) -> float | np.ndarray:
    """``log det M``; ``-inf`` for a singular or indefinite matrix. Batched over
    leading axes."""
    sign, val = np.linalg.slogdet(_matrix(m))
    out = np.where(sign > 0, val, -np.inf)
    return float(out) if out.ndim == 0 else out


TRIL_ROWS, TRIL_COLS = np.tril_indices(6)
"""Row/column indices of the 21 lower-triangle entries of a 6x6 matrix, in the
order of the packed layout of :func:`log_det_packed`."""


def pack_lower(m: ArrayLike) -> np.ndarray:
    """Lower triangles of symmetric 6x6 matrices (..., 6, 6) as a packed (21, ...)
    array (row-major lower triangle, :data:`TRIL_ROWS`/:data:`TRIL_COLS`)."""
    arr = _matrix(m)
    if arr.shape[-1] != 6:
        raise ValueError(f"pack_lower expects 6x6 matrices, got shape {arr.shape}")
    return np.moveaxis(arr[..., TRIL_ROWS, TRIL_COLS], -1, 0)


def log_det_packed(mp: ArrayLike) -> np.ndarray:
    """``log det M`` of a batch of symmetric 6x6 matrices in packed layout (21, k)
    (:func:`pack_lower`); ``-inf`` where M is not positive definite.

    An unrolled Cholesky factorization on contiguous length-k vectors: several
    times faster than :func:`numpy.linalg.slogdet` on (k, 6, 6) for the ~1000
    candidate designs scored per call.
    """
    a = np.asarray(mp, dtype=float)
    if a.shape[0] != 21:
        raise ValueError(f"packed matrices must have 21 rows, got shape {a.shape}")
    idx = {(int(i), int(j)): q for q, (i, j) in enumerate(zip(TRIL_ROWS, TRIL_COLS))}
    low: dict[tuple[int, int], np.ndarray] = {}
    out = np.zeros(a.shape[1:])
    with np.errstate(invalid="ignore", divide="ignore"):
        for j in range(6):
            s = a[idx[j, j]]
            for k in range(j):
                s = s - low[j, k] * low[j, k]
            out += np.log(s)
            d = np.sqrt(s)
            inv = 1.0 / d
            for i in range(j + 1, 6):
                t = a[idx[i, j]]
                for k in range(j):
                    t = t - low[i, k] * low[j, k]
                low[i, j] = t * inv
    return np.where(np.isfinite(out), out, -np.inf)


def a_criterion(m: ArrayLike) -> float:
    """``tr(M^-1)``; ``inf`` if M is singular."""
    try:
        return float(np.trace(np.linalg.inv(_matrix(m))))
    except np.linalg.LinAlgError:
        return float("inf")


def d_criterion(m: ArrayLike) -> float:
    """``-log det M``; ``inf`` if M is not positive definite."""
    return -float(log_det(m))


def e_criterion(m: ArrayLike) -> float:
    """``lambda_max(M^-1) = 1 / lambda_min(M)``; ``inf`` if ``lambda_min <= 0``."""
    lam = np.linalg.eigvalsh(_matrix(m))[0]
    return float(1.0 / lam) if lam > 0.0 else float("inf")


def criterion_value(m: ArrayLike, criterion: str) -> float:
    """Exact criterion Psi(M) (to be minimized)."""
    c = check_criterion(criterion)
    return {"A": a_criterion, "D": d_criterion, "E": e_criterion}[c](m)


def cholesky_casadi(m: Any) -> list[list[Any]]:
    """Unrolled lower Cholesky factor of a symbolic SPD matrix (n x n).

    Returns the factor as a nested list ``L[i][j]`` (j <= i) of expressions.
    """
    n = m.shape[0]
    low: list[list[Any]] = [[0.0] * n for _ in range(n)]
    for j in range(n):
        s = m[j, j]
        for k in range(j):
            s = s - low[j][k] * low[j][k]
        low[j][j] = ca.sqrt(s)
        for i in range(j + 1, n):
            s = m[i, j]
            for k in range(j):
                s = s - low[i][k] * low[j][k]
            low[i][j] = s / low[j][j]
    return low


def _lower_inverse(low: list[list[Any]]) -> list[list[Any]]:
    n = len(low)
    inv: list[list[Any]] = [[0.0] * n for _ in range(n)]
    for i in range(n):
        inv[i][i] = 1.0 / low[i][i]
        for j in range(i):
            s = 0.0
            for k in range(j, i):
                s = s + low[i][k] * inv[k][j]
            inv[i][j] = -s / low[i][i]
    return inv


def criterion_casadi(m: Any, criterion: str, *, e_power: int = E_POWER) -> Any:
    """Symbolic NLP objective for an SPD information matrix ``m`` (SX/MX n x n).

    D and A are exact; E is the log of the Kiefer Phi_p surrogate (module
    docstring). ``e_power`` must be a power of two.
    """
    c = check_criterion(criterion)
    low = cholesky_casadi(m)
    n = len(low)
    if c == "D":
        return -2.0 * ca.sum1(ca.vertcat(*[ca.log(low[i][i]) for i in range(n)]))
    inv = _lower_inverse(low)
    if c == "A":
        return ca.sum1(ca.vertcat(*[inv[i][j] ** 2 for i in range(n) for j in range(i + 1)]))
    if e_power < 1 or e_power & (e_power - 1):
        raise ValueError(f"e_power must be a power of two, got {e_power}")
    li: Any = ca.SX.zeros(n, n) if isinstance(m, ca.SX) else ca.MX.zeros(n, n)
    for i in range(n):
        for j in range(i + 1):
            li[i, j] = inv[i][j]
    cov = ca.mtimes(li.T, li)  # M^-1
    t = ca.trace(cov)
    b = cov / t
    p = 1
    while p < e_power:
        b = ca.mtimes(b, b)
        p *= 2
    return ca.log(t) + ca.log(ca.trace(b)) / e_power


def e_surrogate(m: ArrayLike, *, e_power: int = E_POWER) -> float:
    """numpy value of the E surrogate ``log Phi_p`` (for tests/diagnostics)."""
    lam = np.linalg.eigvalsh(_matrix(m))
    inv = 1.0 / lam
    t = inv.sum()
    return float(np.log(t) + np.log(np.sum((inv / t) ** e_power)) / e_power)
