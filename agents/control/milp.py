"""A small, fast MILP modelling layer over HiGHS (highspy), thesis sec. 2.3.2-2.3.3.

The MPC rebuilds its mixed-integer program (2.20) every control step, so the
model is accumulated in numpy arrays and handed to HiGHS in one ``passModel``
call with a row-wise sparse matrix; there are no per-element highspy calls.

* Columns (variables) live in growing arrays: lower/upper bound, cost and
  integrality. :meth:`Milp.add_vars` returns their indices as an integer array
  of any shape, which is how callers address them (``pos[k, axis]``).
* Rows are added in vectorized blocks, ``lb <= sum_j coefs[r, j] * x[idx[r, j]]
  <= ub``, kept as COO triplets until :meth:`Milp.solve`.
* Big-M helpers implement (2.14) implications/equivalences, (2.17) binary
  products and (2.18) binary x continuous products. Their ``m``/``M`` are
  computed by interval arithmetic from the current column bounds
  (:meth:`Milp.expr_bounds`), never guessed; an unbounded expression raises
  ``ValueError`` (bound the variables first).
* :meth:`Milp.solve` returns a frozen :class:`MilpResult` whose ``status`` the
  caller must branch on; HiGHS reports ``kOk`` for infeasible models, so the
  model status and the primal solution status are read instead.

Linear expressions are written ``h(x) = coefs . x[idx] + const`` with ``idx`` and
``coefs`` of shape ``(R, K)`` (``R`` expressions of ``K`` terms; a 1-D pair is
one expression) and ``const`` of shape ``(R,)``; every helper is vectorized over
the ``R`` expressions.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

import highspy
import numpy as np
from numpy.typing import ArrayLike, NDArray

logger = logging.getLogger(__name__)

INF = float(highspy.kHighsInf)

MilpStatus = Literal["optimal", "feasible", "infeasible", "no_solution", "error"]

IntArray = NDArray[np.int64]
FloatArray = NDArray[np.float64]

_HMS = highspy.HighsModelStatus
_LIMIT_STATUSES = {
    _HMS.kTimeLimit,
    _HMS.kIterationLimit,
    _HMS.kSolutionLimit,
    _HMS.kInterrupt,
    _HMS.kObjectiveBound,
    _HMS.kObjectiveTarget,
    _HMS.kMemoryLimit,
    _HMS.kUnknown,
}
_FEASIBLE_PRIMAL = 2  # HiGHS SolutionStatus kSolutionStatusFeasible

# highspy.Highs wraps the core class with Python callbacks whose set-up prints the
# HiGHS banner to stdout once per process, before output_flag can be cleared. The
# core class has the same solver API (run, passModel, setSolution, getInfo) and
# stays silent; fall back to the public class if a highspy version lacks it.
_HIGHS_CLASS: Any = getattr(getattr(highspy, "_core", None), "_Highs", None) or highspy.Highs


def new_highs() -> Any:
    """A HiGHS instance with logging off (no banner, no solver log)."""
    h = _HIGHS_CLASS()
    h.setOptionValue("output_flag", False)
    return h


@dataclass(frozen=True)
class MilpResult:
    """Outcome of one :meth:`Milp.solve`.

    Attributes:
        status: ``optimal`` (proved within the gap), ``feasible`` (a limit was hit
            with an incumbent), ``infeasible``, ``no_solution`` (a limit was hit
            without an incumbent) or ``error``.
        x: column values, shape ``(num_cols,)``; ``None`` unless status is optimal
            or feasible.
        objective: objective value of ``x`` (``nan`` without a solution).
        mip_gap: relative MIP gap at return (``inf`` if unknown, 0 for LPs).
        solve_time_s: HiGHS run time [s] as reported by HiGHS.
        node_count: branch-and-bound nodes explored.
        message: HiGHS model status text (or the error).
    """

    status: MilpStatus
    x: FloatArray | None
    objective: float
    mip_gap: float
    solve_time_s: float
    node_count: int
    message: str

    @property
    def ok(self) -> bool:
        """True when a primal solution is available (optimal or feasible)."""
        return self.status in ("optimal", "feasible")


_SCALARS = (int, float, np.integer, np.floating)


def _fill(value: ArrayLike, shape: tuple[int, ...], dtype: type = np.float64) -> NDArray[Any]:
    """``value`` broadcast to ``shape`` (read-only view or fresh array); fast for scalars."""
    if isinstance(value, _SCALARS):
        return np.full(shape, value, dtype=dtype)
    a: NDArray[Any] = np.asarray(value, dtype=dtype)
    if a.shape == shape:
        return a
    return np.broadcast_to(a, shape)


def _as_rows(idx: ArrayLike, coefs: ArrayLike) -> tuple[IntArray, FloatArray]:
    """Normalize ``(idx, coefs)`` to 2-D arrays of equal shape ``(R, K)``."""
    i = np.asarray(idx, dtype=np.int64)
    if i.ndim == 1:
        i = i[None, :]
    if i.ndim != 2:
        raise ValueError(f"idx must be 1-D or 2-D, got shape {i.shape}")
    return i, _fill(coefs, i.shape)


def _vec(value: ArrayLike, n: int, what: str) -> FloatArray:
    try:
        return _fill(value, (n,))
    except ValueError as exc:
        raise ValueError(f"{what}: cannot broadcast shape {np.shape(value)} to ({n},)") from exc


@dataclass
class Milp:
    """A mixed-integer linear program under construction (minimization).

    Example:
        >>> m = Milp()
        >>> x = m.add_vars(2, lb=0.0, ub=4.0, cost=[-1.0, -2.0])
        >>> _ = m.add_rows(x, [1.0, 1.0], ub=5.0)
        >>> m.solve(time_limit_s=1.0).objective
        -9.0
    """

    _capacity: int = 1024
    _ncols: int = 0
    _lb: FloatArray = field(default_factory=lambda: np.empty(1024))
    _ub: FloatArray = field(default_factory=lambda: np.empty(1024))
    _cost: FloatArray = field(default_factory=lambda: np.empty(1024))
    _integ: NDArray[np.int32] = field(default_factory=lambda: np.empty(1024, dtype=np.int32))
    _nrows: int = 0
    _row_blocks: list[IntArray] = field(default_factory=list)
    _col_blocks: list[IntArray] = field(default_factory=list)
    _val_blocks: list[FloatArray] = field(default_factory=list)
    _rlb_blocks: list[FloatArray] = field(default_factory=list)
    _rub_blocks: list[FloatArray] = field(default_factory=list)
    offset: float = 0.0
    names: dict[str, IntArray] = field(default_factory=dict)

    # ------------------------------------------------------------------ columns
    @property
    def num_cols(self) -> int:
        """Number of columns (variables) added so far."""
        return self._ncols

    @property
    def num_rows(self) -> int:
        """Number of rows (constraints) added so far."""
        return self._nrows

    @property
    def num_integer(self) -> int:
        """Number of integer (incl. binary) columns."""
        return int(np.count_nonzero(self._integ[: self._ncols]))

    def _grow(self, need: int) -> None:
        cap = self._capacity
        if need <= cap:
            return
        while cap < need:
            cap *= 2
        for name in ("_lb", "_ub", "_cost", "_integ"):
            old = getattr(self, name)
            new = np.empty(cap, dtype=old.dtype)
            new[: self._ncols] = old[: self._ncols]
            setattr(self, name, new)
        self._capacity = cap

    def add_vars(
        self,
        shape: int | tuple[int, ...],
        *,
        lb: ArrayLike = 0.0,
        ub: ArrayLike = INF,
        cost: ArrayLike = 0.0,
        binary: bool = False,
        integer: bool = False,
        name: str | None = None,
    ) -> IntArray:
        """Add a block of columns.

        Args:
            shape: number of columns or the shape of the returned index array.
            lb, ub: bounds, broadcast to ``shape`` (``+-INF`` for none). Binary
                columns default to ``[0, 1]`` and their bounds are clipped to it.
            cost: objective coefficients, broadcast to ``shape``.
            binary: binary columns.
            integer: general integer columns.
            name: optional key under which the indices are kept in ``names``.

        Returns:
            Column indices with the requested shape.
        """
        shp = (shape,) if isinstance(shape, int | np.integer) else tuple(shape)
        n = int(np.prod(shp, dtype=np.int64))
        start = self._ncols
        self._grow(start + n)
        sl = slice(start, start + n)
        if binary:
            lb = min(max(lb, 0.0), 1.0) if isinstance(lb, _SCALARS) else np.clip(lb, 0.0, 1.0)
            ub = min(max(ub, 0.0), 1.0) if isinstance(ub, _SCALARS) else np.clip(ub, 0.0, 1.0)
        self._lb[sl] = _fill(lb, shp).ravel()
        self._ub[sl] = _fill(ub, shp).ravel()
        if np.any(self._lb[sl] > self._ub[sl]):
            raise ValueError("add_vars: lb > ub")
        self._cost[sl] = _fill(cost, shp).ravel()
        self._integ[sl] = 1 if (binary or integer) else 0
        self._ncols = start + n
        idx = np.arange(start, start + n, dtype=np.int64).reshape(shp)
        if name is not None:
            self.names[name] = idx
        return idx

    def add_var(
        self, *, lb: float = 0.0, ub: float = INF, cost: float = 0.0, binary: bool = False
    ) -> int:
        """Add one column; returns its index."""
        return int(self.add_vars(1, lb=lb, ub=ub, cost=cost, binary=binary)[0])

    def bounds(self, idx: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Current ``(lb, ub)`` of the columns ``idx`` (same shape as ``idx``)."""
        i = np.asarray(idx, dtype=np.int64)
        return self._lb[i], self._ub[i]

    def set_bounds(self, idx: ArrayLike, *, lb: ArrayLike | None = None,
                   ub: ArrayLike | None = None) -> None:
        """Overwrite bounds of existing columns (e.g. tightening before Big-M)."""
        i = np.asarray(idx, dtype=np.int64).ravel()
        if lb is not None:
            self._lb[i] = _fill(lb, np.shape(idx)).ravel()
        if ub is not None:
            self._ub[i] = _fill(ub, np.shape(idx)).ravel()
        if np.any(self._lb[i] > self._ub[i]):
            raise ValueError("set_bounds: lb > ub")

    def is_integer(self, idx: ArrayLike) -> NDArray[np.bool_]:
        """Whether the columns ``idx`` are integer."""
        return self._integ[np.asarray(idx, dtype=np.int64)] != 0

    def add_cost(self, idx: ArrayLike, coefs: ArrayLike, const: float = 0.0) -> None:
        """Add ``coefs . x[idx] + const`` to the objective (duplicates accumulate)."""
        i = np.asarray(idx, dtype=np.int64).ravel()
        c = _fill(coefs, np.shape(idx)).ravel()
        if i.size:
            n = self._ncols
            self._cost[:n] += np.bincount(i, weights=c, minlength=n)[:n]
        self.offset += float(const)

    @property
    def cost(self) -> FloatArray:
        """Objective coefficients (a copy), shape ``(num_cols,)``."""
        return self._cost[: self._ncols].copy()

    @property
    def col_lb(self) -> FloatArray:
        """Column lower bounds (a copy)."""
        return self._lb[: self._ncols].copy()

    @property
    def col_ub(self) -> FloatArray:
        """Column upper bounds (a copy)."""
        return self._ub[: self._ncols].copy()

    # --------------------------------------------------------------------- rows
    def add_rows(
        self,
        idx: ArrayLike,
        coefs: ArrayLike,
        *,
        lb: ArrayLike = -INF,
        ub: ArrayLike = INF,
    ) -> IntArray:
        """Add rows ``lb <= sum_j coefs[r, j] x[idx[r, j]] <= ub``.

        Args:
            idx: column indices, shape ``(R, K)`` (or ``(K,)`` for one row).
            coefs: coefficients broadcastable to ``idx``'s shape. Zero
                coefficients are dropped; repeated columns in a row are summed.
            lb, ub: row bounds broadcastable to ``(R,)``.

        Returns:
            The new row indices, shape ``(R,)``.
        """
        i, c = _as_rows(idx, coefs)
        r, k = i.shape
        if r == 0:
            return np.empty(0, dtype=np.int64)
        if i.size and (i.min() < 0 or i.max() >= self._ncols):
            raise ValueError("add_rows: column index out of range")
        rows = np.arange(self._nrows, self._nrows + r, dtype=np.int64)
        self._row_blocks.append(np.repeat(rows, k))
        self._col_blocks.append(i.ravel())
        self._val_blocks.append(np.ascontiguousarray(c, dtype=np.float64).ravel())
        self._rlb_blocks.append(_vec(lb, r, "add_rows lb").copy())
        self._rub_blocks.append(_vec(ub, r, "add_rows ub").copy())
        self._nrows += r
        return rows

    def add_row(self, idx: ArrayLike, coefs: ArrayLike, *, lb: float = -INF,
                ub: float = INF) -> int:
        """Add one row; returns its index."""
        return int(self.add_rows(np.asarray(idx)[None, :] if np.ndim(idx) == 1 else idx,
                                 coefs, lb=lb, ub=ub)[0])

    # --------------------------------------------------------------- intervals
    def expr_bounds(
        self, idx: ArrayLike, coefs: ArrayLike, const: ArrayLike = 0.0
    ) -> tuple[FloatArray, FloatArray]:
        """Interval bounds ``(m, M)`` of ``h = coefs . x[idx] + const`` over the column box.

        These are the (2.15)/(2.16) constants computed by interval arithmetic,
        valid (possibly not tight) for any point inside the bounds.

        Returns:
            ``(m, M)``, each of shape ``(R,)``; may be ``+-inf`` when a column
            with a nonzero coefficient is unbounded.
        """
        i, c = _as_rows(idx, coefs)
        with np.errstate(invalid="ignore"):
            p1 = c * self._lb[i]
            p2 = c * self._ub[i]
        # fmin/fmax skip the nan of 0 * inf (a zero coefficient on an unbounded column)
        mn = np.fmin(p1, p2).sum(axis=1)
        mx = np.fmax(p1, p2).sum(axis=1)
        if np.isnan(mn).any() or np.isnan(mx).any():
            zero = c == 0
            mn = np.where(zero, 0.0, np.fmin(p1, p2)).sum(axis=1)
            mx = np.where(zero, 0.0, np.fmax(p1, p2)).sum(axis=1)
        k = _vec(const, i.shape[0], "const")
        return mn + k, mx + k

    def _finite_bounds(self, idx: IntArray, coefs: FloatArray, const: FloatArray,
                       what: str) -> tuple[FloatArray, FloatArray]:
        m, big = self.expr_bounds(idx, coefs, const)
        if not (np.all(np.isfinite(m)) and np.all(np.isfinite(big))):
            raise ValueError(f"{what}: expression is unbounded; bound its variables first")
        return m, big

    # ----------------------------------------------------------- Big-M helpers
    def add_implication(
        self,
        delta: ArrayLike,
        idx: ArrayLike,
        coefs: ArrayLike,
        const: ArrayLike = 0.0,
        *,
        when: int = 1,
    ) -> IntArray:
        """``[delta = when] => [h(x) <= 0]`` (2.14a with ``delta`` or ``1 - delta``).

        ``when=1``: ``h(x) <= M (1 - delta)``; ``when=0``: ``h(x) <= M delta``,
        with ``M = max h`` over the column box. Rows whose ``M <= 0`` (the
        implication always holds) are skipped.

        Returns:
            Indices of the rows added.
        """
        if when not in (0, 1):
            raise ValueError("when must be 0 or 1")
        i, c = _as_rows(idx, coefs)
        r = i.shape[0]
        k = _vec(const, r, "const")
        d = _fill(delta, (r,), np.int64)
        _, big = self._finite_bounds(i, c, k, "add_implication")
        need = big > 0
        if not np.any(need):
            return np.empty(0, dtype=np.int64)
        i, c, k, d, big = i[need], c[need], k[need], d[need], big[need]
        # when=1: c.x + M delta <= M - k ; when=0: c.x - M delta <= -k
        sign = 1.0 if when == 1 else -1.0
        ii = np.concatenate([i, d[:, None]], axis=1)
        cc = np.concatenate([c, (sign * big)[:, None]], axis=1)
        ub = (big - k) if when == 1 else -k
        return self.add_rows(ii, cc, ub=ub)

    def add_reverse_implication(
        self,
        delta: ArrayLike,
        idx: ArrayLike,
        coefs: ArrayLike,
        const: ArrayLike = 0.0,
        *,
        eps: float = 1e-6,
        when: int = 1,
    ) -> IntArray:
        """``[h(x) <= 0] => [delta = when]`` (2.14d), i.e. ``delta != when => h >= eps``.

        ``when=1``: ``h >= eps + (m - eps) delta``; ``when=0``:
        ``h >= eps + (m - eps)(1 - delta)``, with ``m = min h`` over the box.
        Rows whose ``m >= eps`` (always true) are skipped.
        """
        if when not in (0, 1):
            raise ValueError("when must be 0 or 1")
        i, c = _as_rows(idx, coefs)
        r = i.shape[0]
        k = _vec(const, r, "const")
        d = _fill(delta, (r,), np.int64)
        m, _ = self._finite_bounds(i, c, k, "add_reverse_implication")
        need = m < eps
        if not np.any(need):
            return np.empty(0, dtype=np.int64)
        i, c, k, d, m = i[need], c[need], k[need], d[need], m[need]
        ii = np.concatenate([i, d[:, None]], axis=1)
        if when == 1:
            # c.x + k - (m - eps) delta >= eps
            cc = np.concatenate([c, (-(m - eps))[:, None]], axis=1)
            lb = eps - k
        else:
            # c.x + k + (m - eps) delta >= m
            cc = np.concatenate([c, (m - eps)[:, None]], axis=1)
            lb = m - k
        return self.add_rows(ii, cc, lb=lb)

    def add_equivalence(
        self,
        delta: ArrayLike,
        idx: ArrayLike,
        coefs: ArrayLike,
        const: ArrayLike = 0.0,
        *,
        eps: float = 1e-6,
        when: int = 1,
    ) -> IntArray:
        """``[delta = when] <=> [h(x) <= 0]`` (2.14e); ``h in (0, eps)`` is excluded.

        Returns:
            Indices of the rows added (both directions).
        """
        a = self.add_implication(delta, idx, coefs, const, when=when)
        b = self.add_reverse_implication(delta, idx, coefs, const, eps=eps, when=when)
        return np.concatenate([a, b])

    def add_and(self, d1: ArrayLike, d2: ArrayLike) -> IntArray:
        """New binaries ``d3 = d1 * d2`` (2.17), vectorized; returns ``d3``."""
        a = np.atleast_1d(np.asarray(d1, dtype=np.int64))
        b = _fill(d2, a.shape, np.int64)
        d3 = self.add_vars(a.shape, binary=True)
        a1, b1, c1 = a.ravel(), b.ravel(), d3.ravel()
        n = a1.size
        idx = np.concatenate([
            np.stack([a1, c1], axis=1),
            np.stack([b1, c1], axis=1),
        ])
        self.add_rows(idx, np.array([-1.0, 1.0]), ub=0.0)
        self.add_rows(np.stack([a1, b1, c1], axis=1), np.array([1.0, 1.0, -1.0]),
                      ub=np.ones(n))
        return d3

    def add_product(
        self,
        delta: ArrayLike,
        idx: ArrayLike,
        coefs: ArrayLike,
        const: ArrayLike = 0.0,
    ) -> IntArray:
        """New continuous ``z = delta * h(x)`` (2.18), vectorized over rows; returns ``z``.

        ``z`` gets the bounds ``[min(0, m), max(0, M)]``.
        """
        i, c = _as_rows(idx, coefs)
        r = i.shape[0]
        k = _vec(const, r, "const")
        d = _fill(delta, (r,), np.int64)
        m, big = self._finite_bounds(i, c, k, "add_product")
        z = self.add_vars(r, lb=np.minimum(0.0, m), ub=np.maximum(0.0, big))
        one = np.ones((r, 1))
        # z - M delta <= 0 ; z - m delta >= 0
        self.add_rows(np.stack([z, d], axis=1), np.concatenate([one, -big[:, None]], axis=1),
                      ub=0.0)
        self.add_rows(np.stack([z, d], axis=1), np.concatenate([one, -m[:, None]], axis=1),
                      lb=0.0)
        # z - h - m delta <= -m  (z <= h - m (1 - delta))
        # z - h - M delta >= -M  (z >= h - M (1 - delta))
        zz = np.concatenate([z[:, None], i, d[:, None]], axis=1)
        self.add_rows(zz, np.concatenate([one, -c, -m[:, None]], axis=1), ub=k - m)
        self.add_rows(zz, np.concatenate([one, -c, -big[:, None]], axis=1), lb=k - big)
        return z

    def add_abs(
        self,
        idx: ArrayLike,
        coefs: ArrayLike,
        const: ArrayLike = 0.0,
        *,
        weight: ArrayLike = 0.0,
    ) -> IntArray:
        """New ``t >= |h(x)|`` per row (epigraph of the L1 norm); cost ``weight * t``.

        With a positive weight (and nothing else pushing ``t`` up) ``t = |h|`` at
        the optimum. Returns ``t``, shape ``(R,)``.
        """
        i, c = _as_rows(idx, coefs)
        r = i.shape[0]
        k = _vec(const, r, "const")
        m, big = self.expr_bounds(i, c, k)
        tub = np.maximum(np.abs(m), np.abs(big))
        t = self.add_vars(r, lb=0.0, ub=tub, cost=weight)
        tt = np.concatenate([t[:, None], i], axis=1)
        one = np.ones((r, 1))
        self.add_rows(tt, np.concatenate([one, -c], axis=1), lb=k)   # t - h >= 0
        self.add_rows(tt, np.concatenate([one, c], axis=1), lb=-k)   # t + h >= 0
        return t

    def add_l1(self, idx: ArrayLike, *, weight: ArrayLike = 1.0) -> IntArray:
        """Penalize ``weight * |x[idx]|`` element-wise; returns the auxiliaries.

        Columns with ``lb >= 0`` (or ``ub <= 0``) get the cost directly, without
        an auxiliary (``|x| = x`` there).
        """
        i = np.asarray(idx, dtype=np.int64).ravel()
        w = _fill(weight, np.shape(idx)).ravel()
        lo, hi = self._lb[i], self._ub[i]
        nonneg = lo >= 0
        nonpos = hi <= 0
        direct = nonneg | nonpos
        if np.any(direct):
            self.add_cost(i[direct], np.where(nonneg[direct], w[direct], -w[direct]))
        free = ~direct
        if not np.any(free):
            return np.empty(0, dtype=np.int64)
        return self.add_abs(i[free][:, None], 1.0, weight=w[free])

    # -------------------------------------------------------------------- build
    def csr(self) -> tuple[NDArray[np.int32], NDArray[np.int32], FloatArray,
                           FloatArray, FloatArray]:
        """The row-wise matrix ``(start, index, value)`` and row bounds ``(lb, ub)``.

        Zero coefficients are dropped and duplicate ``(row, col)`` entries summed.
        """
        nr = self._nrows
        if nr == 0:
            return (np.zeros(1, dtype=np.int32), np.empty(0, dtype=np.int32),
                    np.empty(0), np.empty(0), np.empty(0))
        rows = np.concatenate(self._row_blocks)
        cols = np.concatenate(self._col_blocks)
        vals = np.concatenate(self._val_blocks)
        keep = vals != 0.0
        if not np.all(keep):
            rows, cols, vals = rows[keep], cols[keep], vals[keep]
        key = rows * np.int64(self._ncols + 1) + cols
        if key.size > 1 and np.any(key[1:] <= key[:-1]):
            order = np.argsort(key, kind="stable")
            key, rows, cols, vals = key[order], rows[order], cols[order], vals[order]
            dup = np.empty(key.size, dtype=bool)
            dup[0] = False
            np.equal(key[1:], key[:-1], out=dup[1:])
            if np.any(dup):
                grp = np.cumsum(~dup) - 1
                vals = np.bincount(grp, weights=vals).astype(np.float64)
                first = ~dup
                rows, cols = rows[first], cols[first]
                keep = vals != 0.0
                rows, cols, vals = rows[keep], cols[keep], vals[keep]
        start = np.zeros(nr + 1, dtype=np.int32)
        np.cumsum(np.bincount(rows, minlength=nr), out=start[1:])
        rlb = np.concatenate(self._rlb_blocks)
        rub = np.concatenate(self._rub_blocks)
        return start, cols.astype(np.int32), vals.astype(np.float64), rlb, rub

    def dense(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Dense ``(A, row_lb, row_ub)`` -- for tests and debugging of small models."""
        start, index, value, rlb, rub = self.csr()
        a = np.zeros((self._nrows, self._ncols))
        for r in range(self._nrows):
            a[r, index[start[r]:start[r + 1]]] = value[start[r]:start[r + 1]]
        return a, rlb, rub

    def row_activity(self, x: ArrayLike) -> FloatArray:
        """``A x`` for a full column vector ``x`` (to check a candidate solution)."""
        xv = np.asarray(x, dtype=float)
        start, index, value, _, _ = self.csr()
        prod = value * xv[index]
        out = np.add.reduceat(prod, start[:-1]) if prod.size else np.zeros(self._nrows)
        empty = start[1:] == start[:-1]
        if np.any(empty):
            out = np.where(empty, 0.0, out)
        return out

    def max_violation(self, x: ArrayLike, *, int_tol: float = 1e-6) -> float:
        """Largest bound, row or integrality violation of ``x`` (0 when feasible)."""
        xv = np.asarray(x, dtype=float)
        n = self._ncols
        viol = 0.0
        if n:
            viol = max(viol, float(np.max(self._lb[:n] - xv, initial=0.0)),
                       float(np.max(xv - self._ub[:n], initial=0.0)))
            integ = self._integ[:n] != 0
            if np.any(integ):
                frac = np.abs(xv[integ] - np.round(xv[integ]))
                viol = max(viol, float(frac.max()) if frac.max() > int_tol else 0.0)
        if self._nrows:
            act = self.row_activity(xv)
            _, _, _, rlb, rub = self.csr()
            viol = max(viol, float(np.max(rlb - act, initial=0.0)),
                       float(np.max(act - rub, initial=0.0)))
        return viol

    def objective_value(self, x: ArrayLike) -> float:
        """``cost . x + offset``."""
        return float(self._cost[: self._ncols] @ np.asarray(x, dtype=float) + self.offset)

    # -------------------------------------------------------------------- solve
    def to_highs(self, *, highs: Any | None = None, relax: bool = False) -> Any:
        """Pass the model to a (new or given, cleared) HiGHS instance, silenced.

        Args:
            highs: an existing instance to reuse (its model is replaced).
            relax: pass the LP relaxation (integrality dropped).
        """
        h = highs if highs is not None else new_highs()
        h.setOptionValue("output_flag", False)
        h.clearModel()
        start, index, value, rlb, rub = self.csr()
        n = self._ncols
        integ = np.zeros(n, dtype=np.int32) if relax else self._integ[:n]
        status = h.passModel(
            n, self._nrows, int(index.size), 2, 1, float(self.offset),
            np.ascontiguousarray(self._cost[:n]), np.ascontiguousarray(self._lb[:n]),
            np.ascontiguousarray(self._ub[:n]), rlb, rub, start, index, value,
            np.ascontiguousarray(integ),
        )
        if status == highspy.HighsStatus.kError:
            raise RuntimeError("HiGHS rejected the model (passModel returned kError)")
        return h

    def solve(
        self,
        *,
        time_limit_s: float = INF,
        mip_rel_gap: float = 1e-4,
        mip_start: ArrayLike | None = None,
        partial_start: tuple[ArrayLike, ArrayLike] | None = None,
        threads: int = 1,
        presolve: Literal["choose", "on", "off"] = "choose",
        random_seed: int = 0,
        relax: bool = False,
        options: Mapping[str, bool | int | float | str] | None = None,
        work_limit_checks: int | None = None,
        interrupt: Callable[[], bool] | None = None,
    ) -> MilpResult:
        """Solve with HiGHS; never raises for solver failures (status ``error``).

        Args:
            time_limit_s: wall-clock limit [s] of the HiGHS run.
            mip_rel_gap: relative gap at which a MIP counts as optimal.
            mip_start: a full column vector passed with ``setSolution``; HiGHS
                checks it and, if feasible, uses it as the first incumbent.
            partial_start: ``(idx, values)`` for some columns only; HiGHS tries
                to complete it (a sub-MIP with those columns fixed) into an
                incumbent. Ignored when ``mip_start`` is given.
            threads: HiGHS threads.
            presolve: HiGHS ``presolve`` option.
            random_seed: HiGHS ``random_seed`` (runs are deterministic for a seed).
            relax: solve the LP relaxation instead (integrality dropped).
            options: further HiGHS options by name (e.g. ``mip_heuristic_effort``).
            work_limit_checks: deterministic work limit of a MIP: interrupt HiGHS
                at its ``work_limit_checks``-th limit check (the MIP interrupt
                callback, run at fixed points of the algorithm: root separation
                rounds, nodes, ...), so that where it stops does not depend on
                the machine's speed. ``None``: no such limit. (``mip_max_nodes``
                does not bound the root node, where small MILPs spend their time.)
            interrupt: optional predicate polled at the same MIP limit checks;
                HiGHS stops (status ``feasible``/``no_solution``) once it returns
                True -- e.g. a CPU-time budget, which HiGHS' wall-clock
                ``time_limit`` cannot express on a shared machine.

        Returns:
            A :class:`MilpResult`.
        """
        try:
            h = self.to_highs(relax=relax)
            h.setOptionValue("time_limit", float(max(time_limit_s, 0.0)))
            h.setOptionValue("mip_rel_gap", float(mip_rel_gap))
            h.setOptionValue("threads", int(threads))
            h.setOptionValue("presolve", presolve)
            h.setOptionValue("random_seed", int(random_seed))
            for key, val in (options or {}).items():
                if h.setOptionValue(key, val) == highspy.HighsStatus.kError:
                    raise ValueError(f"bad HiGHS option {key}={val!r}")
            if mip_start is not None:
                start = np.asarray(mip_start, dtype=float)
                if start.shape != (self._ncols,):
                    raise ValueError(f"mip_start shape {start.shape} != ({self._ncols},)")
                sol = highspy.HighsSolution()
                sol.col_value = start.tolist()
                sol.value_valid = True
                if h.setSolution(sol) == highspy.HighsStatus.kError:
                    logger.debug("HiGHS rejected the MIP start")
            elif partial_start is not None:
                pidx = np.asarray(partial_start[0], dtype=np.int32).ravel()
                pval = np.asarray(partial_start[1], dtype=float).ravel()
                if pidx.shape != pval.shape:
                    raise ValueError("partial_start: idx and values differ in size")
                if h.setSolution(int(pidx.size), pidx, pval) == highspy.HighsStatus.kError:
                    logger.debug("HiGHS rejected the partial MIP start")
            if (work_limit_checks is not None or interrupt is not None) and not relax:
                _interrupt_after(h, None if work_limit_checks is None else int(work_limit_checks),
                                 interrupt)
            h.run()
        except Exception as exc:  # noqa: BLE001 - a solver failure must not reach the loop
            logger.warning("MILP solve failed: %s", exc)
            return MilpResult("error", None, float("nan"), INF, 0.0, 0, str(exc))
        return _result(h, self._ncols)


def _interrupt_after(h: Any, checks: int | None,
                     interrupt: Callable[[], bool] | None = None) -> None:
    """Make HiGHS stop at its ``checks``-th MIP limit check, or at the first
    check where ``interrupt()`` is true (status: interrupted)."""
    if checks is not None and checks < 1:
        raise ValueError(f"work_limit_checks must be >= 1, got {checks}")
    count = [0]

    def callback(_type: Any, _msg: str, _out: Any, data_in: Any, _user: Any) -> None:
        count[0] += 1
        if data_in is not None and ((checks is not None and count[0] >= checks)
                                    or (interrupt is not None and interrupt())):
            data_in.user_interrupt = True

    h.setCallback(callback, None)
    h.startCallback(highspy.cb.HighsCallbackType.kCallbackMipInterrupt)


def _result(h: Any, ncols: int) -> MilpResult:
    ms = h.getModelStatus()
    info = h.getInfo()
    msg = h.modelStatusToString(ms)
    have = info.primal_solution_status == _FEASIBLE_PRIMAL
    run_time = float(h.getRunTime())
    nodes = int(max(info.mip_node_count, 0))
    gap = float(info.mip_gap) if np.isfinite(info.mip_gap) else INF
    x = np.asarray(h.getSolution().col_value, dtype=float)[:ncols] if have else None
    obj = float(info.objective_function_value) if have else float("nan")
    status: MilpStatus
    if ms == _HMS.kOptimal:
        status = "optimal" if have else "error"
        if ncols and not have:
            msg += " (no primal solution)"
        gap = 0.0 if gap == INF else gap
    elif ms in (_HMS.kInfeasible, _HMS.kUnboundedOrInfeasible):
        status, x, obj = "infeasible", None, float("nan")
    elif ms in _LIMIT_STATUSES:
        status = "feasible" if have else "no_solution"
    elif ms == _HMS.kModelEmpty:
        status, x, obj = "optimal", np.zeros(0), float(h.getInfo().objective_function_value)
    else:
        status = "error"
        x, obj = None, float("nan")
    return MilpResult(status, x, obj, gap, run_time, nodes, msg)
