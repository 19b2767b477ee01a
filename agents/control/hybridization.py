"""Optimal hybridization (thesis eq. 2.8) of the fixed-wing heading nonlinearity.

The fixed-wing model (2.27) contains ``cos(phi)`` and ``sin(phi)``. Sec. 2.4.1
replaces ``f(phi) = (sin phi, cos phi)`` on ``[-pi, pi]`` by a continuous piecewise
affine (PWA) function with ``n = 8`` partitions ``S_i = [phi_{i-1}, phi_i]``,
``phi_0 = -pi``, ``phi_n = pi``, chosen by the NLP (2.8): minimize the integrated
squared error

    sum_i  int_{S_i} || f(phi) - f_lin^i(phi) ||_2^2 dphi

over the inner breakpoints ``phi_1 < ... < phi_{n-1}`` and the knot values
``z_j = f_lin(phi_j)`` (shared by neighbouring partitions, so the fit is
continuous), with the periodicity constraint ``z_0 = z_n`` (sec. 2.4.1). The
integral of every partition is evaluated in closed form, so the NLP is exact.

What the NLP gives versus Table 2.1
-----------------------------------
Unbounded, the problem is invariant under rotating the circle, and ``+-pi`` is a
pinned knot, so its optimum is the *uniform* partition ``phi_j = -pi + j pi/4``
with knot values ``1.05239 (cos phi_j, sin phi_j)`` and objective ``3.8332e-3``
(:data:`OPTIMAL_8`); every start of the multistart lands there. Table 2.1 is far
from it (0.364 rad in the breakpoints, 0.373 in the values) and its objective is
``7.113e-3``.

Sec. 2.4.1 writes ``f_hat: [-pi, pi] -> [-1, 1]^2``. Read as a constraint on the
knot values (``HybridizationOptions(value_bound=1.0)``) it breaks the rotation
invariance: the optimum (:data:`BOXED_8`, objective ``6.4718e-3``, unique up to
the mirror ``phi -> -phi``) puts four knots on the bound and has the table's
non-uniform shape (partition widths growing from 0.59 to 0.95 rad, as the table's
0.61 to 0.98). It is the closest formulation we found, but not within the issue's
1e-3: 0.051 rad in the breakpoints, 0.048 in the values. Even with the table's
breakpoints held fixed, the bounded optimal knot values differ from the printed
ones by up to 0.009 (0.0023 at the knots off the bound), and the table's values
at the four bound knots lie strictly inside it (0.980-0.995), where a converged
solve puts them on it. Our guess: the table comes from an interior-point solve
stopped before convergence (its objective is 10 % above :data:`BOXED_8`'s).
The variants tried and their distances are listed in docs/numerics.md. We
ship :data:`TABLE_2_1` (printed values, for reproducing the thesis' model),
:data:`OPTIMAL_8` and :data:`BOXED_8` (each tested against :func:`hybridize`).
Note the printed table lists each knot value as ``(cos, sin)`` although its row
label says ``(sin, cos)`` (at ``phi = -pi`` it prints ``(-0.9942, 0.0012)``);
:data:`TABLE_2_1` stores it as ``(sin, cos)``.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import NDArray

logger = logging.getLogger(__name__)

__all__ = [
    "HybridizationOptions",
    "PwaHeading",
    "TABLE_2_1",
    "OPTIMAL_8",
    "BOXED_8",
    "hybridize",
    "max_deviation",
    "optimal_values",
    "integrated_squared_error",
]


@dataclass(frozen=True)
class PwaHeading:
    """A continuous PWA approximation of ``(sin phi, cos phi)`` on ``[-pi, pi]``.

    Attributes:
        breakpoints_rad: ``(n+1,)`` increasing knots, first ``-pi``, last ``pi`` [rad].
        sin_values: ``(n+1,)`` values of the sin approximation at the knots.
        cos_values: ``(n+1,)`` values of the cos approximation at the knots.
        objective: the integrated squared error (2.8a) of this approximation.
    """

    breakpoints_rad: tuple[float, ...]
    sin_values: tuple[float, ...]
    cos_values: tuple[float, ...]
    objective: float = float("nan")

    @property
    def n_partitions(self) -> int:
        return len(self.breakpoints_rad) - 1

    def slopes_offsets(self) -> tuple[NDArray[np.float64], ...]:
        """``(m_sin, c_sin, m_cos, c_cos)``, each ``(n,)``, as in (2.29).

        On partition ``i``: ``sin phi ~ m_sin[i] phi + c_sin[i]`` and likewise cos.
        """
        bp = np.asarray(self.breakpoints_rad, dtype=float)
        zs = np.asarray(self.sin_values, dtype=float)
        zc = np.asarray(self.cos_values, dtype=float)
        h = np.diff(bp)
        m_sin = np.diff(zs) / h
        m_cos = np.diff(zc) / h
        c_sin = zs[:-1] - m_sin * bp[:-1]
        c_cos = zc[:-1] - m_cos * bp[:-1]
        return m_sin, c_sin, m_cos, c_cos

    def partition_of(self, phi_rad: NDArray[np.float64] | float) -> NDArray[np.int64]:
        """Index of the partition that contains each heading (wrapped to ``[-pi, pi)``)."""
        bp = np.asarray(self.breakpoints_rad, dtype=float)
        phi = np.asarray(phi_rad, dtype=float)
        wrapped = (phi + np.pi) % (2.0 * np.pi) - np.pi
        idx = np.searchsorted(bp, wrapped, side="right") - 1
        return np.clip(idx, 0, self.n_partitions - 1).astype(np.int64)

    def mirrored(self) -> PwaHeading:
        """The image under ``phi -> -phi`` (sin odd, cos even): an equally good fit."""
        return PwaHeading(
            breakpoints_rad=tuple(float(-v) for v in reversed(self.breakpoints_rad)),
            sin_values=tuple(float(-v) for v in reversed(self.sin_values)),
            cos_values=tuple(float(v) for v in reversed(self.cos_values)),
            objective=self.objective,
        )

    def evaluate(self, phi_rad: NDArray[np.float64] | float) -> NDArray[np.float64]:
        """``(..., 2)`` approximation ``(sin, cos)`` at headings wrapped to ``[-pi, pi)``."""
        phi = np.asarray(phi_rad, dtype=float)
        wrapped = (phi + np.pi) % (2.0 * np.pi) - np.pi
        s = np.interp(wrapped, self.breakpoints_rad, self.sin_values)
        c = np.interp(wrapped, self.breakpoints_rad, self.cos_values)
        return np.stack([s, c], axis=-1)


def _segment_error(a: Any, b: Any, za: Any, zb: Any, which: str, *, sym: bool = False) -> Any:
    """Closed-form ``int_a^b (g(phi) - lin(phi))^2 dphi`` for g = sin or cos.

    ``lin`` is the chord through ``(a, za)`` and ``(b, zb)``. ``sym`` selects
    CasADi's sin/cos (symbolic arguments) instead of numpy's.
    """
    sin: Any = ca.sin if sym else np.sin
    cos: Any = ca.cos if sym else np.cos
    h = b - a
    if which == "sin":
        g2 = h / 2 - (sin(2 * b) - sin(2 * a)) / 4
        ia = cos(a) - (sin(b) - sin(a)) / h  # int g (1 - t), t = (phi - a) / h
        ib = -cos(b) + (sin(b) - sin(a)) / h  # int g t
    else:
        g2 = h / 2 + (sin(2 * b) - sin(2 * a)) / 4
        ia = -sin(a) - (cos(b) - cos(a)) / h
        ib = sin(b) + (cos(b) - cos(a)) / h
    lin2 = h * (za * za + za * zb + zb * zb) / 3
    return g2 - 2 * (za * ia + zb * ib) + lin2


def integrated_squared_error(
    breakpoints_rad: NDArray[np.float64] | tuple[float, ...],
    sin_values: NDArray[np.float64] | tuple[float, ...],
    cos_values: NDArray[np.float64] | tuple[float, ...],
) -> float:
    """Objective (2.8a) of a continuous PWA fit of ``(sin, cos)``, in closed form."""
    bp = np.asarray(breakpoints_rad, dtype=float)
    zs = np.asarray(sin_values, dtype=float)
    zc = np.asarray(cos_values, dtype=float)
    if bp.ndim != 1 or bp.size < 2 or zs.shape != bp.shape or zc.shape != bp.shape:
        raise ValueError("breakpoints and values must be 1-D arrays of equal length >= 2")
    if np.any(np.diff(bp) <= 0):
        raise ValueError("breakpoints must be strictly increasing")
    total = 0.0
    for i in range(bp.size - 1):
        total += float(_segment_error(bp[i], bp[i + 1], zs[i], zs[i + 1], "sin"))
        total += float(_segment_error(bp[i], bp[i + 1], zc[i], zc[i + 1], "cos"))
    return total


@dataclass(frozen=True)
class HybridizationOptions:
    """Settings of the hybridization NLP (2.8).

    Attributes:
        n_partitions: number of partitions ``n`` (thesis: 8).
        n_starts: multistart count; with ``uniform_first`` start 0 is the uniform
            partition, the others are random breakpoints drawn from ``seed``.
        uniform_first: whether start 0 is the uniform partition.
        seed: random seed of the multistart.
        min_width_rad: lower bound on each partition's width [rad].
        tol: IPOPT tolerance.
        max_iter: IPOPT iteration limit per start.
        value_bound: if set, every knot value is constrained to
            ``[-value_bound, value_bound]`` -- the codomain ``[-1, 1]^2`` of
            ``f_hat`` in sec. 2.4.1 read as a constraint (``1.0``); this is what
            makes the optimum non-uniform like Table 2.1. ``None``: unbounded
            (a loose ``+-2`` box only keeps IPOPT away from nonsense).
    """

    n_partitions: int = 8
    n_starts: int = 8
    uniform_first: bool = True
    seed: int = 0
    min_width_rad: float = 1e-3
    tol: float = 1e-12
    max_iter: int = 500
    value_bound: float | None = None


def hybridize(options: HybridizationOptions | None = None) -> PwaHeading:
    """Solve (2.8) with the periodicity constraint by CasADi + IPOPT, multistart.

    Returns:
        The best local optimum over all starts.

    Raises:
        RuntimeError: if no start converges (IPOPT status not a success).
    """
    opts = options or HybridizationOptions()
    n = opts.n_partitions
    if n < 2:
        raise ValueError(f"n_partitions must be >= 2, got {n}")
    if opts.n_starts < 1:
        raise ValueError("n_starts must be >= 1")
    if opts.value_bound is not None and not opts.value_bound > 0:
        raise ValueError(f"value_bound must be > 0 or None, got {opts.value_bound}")
    zb = 2.0 if opts.value_bound is None else float(opts.value_bound)
    inner = ca.MX.sym("phi", n - 1)  # type: ignore[arg-type]
    zs = ca.MX.sym("zs", n)  # type: ignore[arg-type]  # knot values 0..n-1; knot n = knot 0
    zc = ca.MX.sym("zc", n)  # type: ignore[arg-type]
    bp = [ca.MX(-np.pi)] + [inner[i] for i in range(n - 1)] + [ca.MX(np.pi)]
    zs_all = [zs[i] for i in range(n)] + [zs[0]]  # periodicity z^{1,l} = z^{n,u}
    zc_all = [zc[i] for i in range(n)] + [zc[0]]
    obj: Any = 0
    for i in range(n):
        obj += _segment_error(bp[i], bp[i + 1], zs_all[i], zs_all[i + 1], "sin", sym=True)
        obj += _segment_error(bp[i], bp[i + 1], zc_all[i], zc_all[i + 1], "cos", sym=True)
    widths = ca.vertcat(*[bp[i + 1] - bp[i] for i in range(n)])
    x = ca.vertcat(inner, zs, zc)
    nlp = {"x": x, "f": obj, "g": widths}
    ipopt_opts: dict[str, Any] = {
        "ipopt.print_level": 0,
        "print_time": False,
        "ipopt.tol": opts.tol,
        "ipopt.max_iter": opts.max_iter,
        "ipopt.sb": "yes",
    }
    solver = ca.nlpsol("hyb", "ipopt", nlp, ipopt_opts)
    rng = np.random.default_rng(opts.seed)
    lbx = np.r_[np.full(n - 1, -np.pi), np.full(2 * n, -zb)]
    ubx = np.r_[np.full(n - 1, np.pi), np.full(2 * n, zb)]
    best: PwaHeading | None = None
    for start in range(opts.n_starts):
        if start == 0 and opts.uniform_first:
            knots = np.linspace(-np.pi, np.pi, n + 1)
        else:
            # Random widths with a floor so the start respects the width bound.
            w = rng.dirichlet(np.ones(n)) * (2 * np.pi - n * 2 * opts.min_width_rad)
            knots = np.r_[-np.pi, -np.pi + np.cumsum(w + 2 * opts.min_width_rad)]
            knots[-1] = np.pi
        x0 = np.r_[knots[1:-1], np.sin(knots[:-1]), np.cos(knots[:-1])]
        x0 = np.clip(x0, lbx, ubx)
        sol = solver(x0=x0, lbx=lbx, ubx=ubx, lbg=opts.min_width_rad, ubg=2 * np.pi)
        stats = solver.stats()
        if not stats.get("success", False):
            logger.warning("hybridization start %d: IPOPT %s", start, stats.get("return_status"))
            continue
        xs = np.asarray(sol["x"], dtype=float).ravel()
        cand = PwaHeading(
            breakpoints_rad=tuple(np.r_[-np.pi, xs[: n - 1], np.pi].tolist()),
            sin_values=tuple(np.r_[xs[n - 1 : 2 * n - 1], xs[n - 1]].tolist()),
            cos_values=tuple(np.r_[xs[2 * n - 1 :], xs[2 * n - 1]].tolist()),
            objective=float(sol["f"]),
        )
        if best is None or cand.objective < best.objective:
            best = cand
    if best is None:
        raise RuntimeError("hybridization NLP (2.8): no start converged")
    return best


def max_deviation(a: PwaHeading, b: PwaHeading) -> tuple[float, float]:
    """``(max |breakpoint difference|, max |knot value difference|)`` of two fits.

    Both must have the same number of partitions. Used to compare a solve of
    (2.8) with Table 2.1 (issue: "within 1e-3").
    """
    if a.n_partitions != b.n_partitions:
        raise ValueError(f"partition counts differ: {a.n_partitions} vs {b.n_partitions}")
    d_bp = float(np.max(np.abs(np.subtract(a.breakpoints_rad, b.breakpoints_rad))))
    d_z = float(
        max(
            np.max(np.abs(np.subtract(a.sin_values, b.sin_values))),
            np.max(np.abs(np.subtract(a.cos_values, b.cos_values))),
        )
    )
    return d_bp, d_z


def optimal_values(breakpoints_rad: NDArray[np.float64] | tuple[float, ...]) -> PwaHeading:
    """Knot values minimizing (2.8a) for *fixed* breakpoints, with periodicity.

    With the breakpoints fixed, (2.8a) is a convex quadratic in the knot values;
    its normal equations are solved exactly here (no IPOPT needed).
    """
    bp = np.asarray(breakpoints_rad, dtype=float)
    if bp.ndim != 1 or bp.size < 3 or np.any(np.diff(bp) <= 0):
        raise ValueError("breakpoints must be a strictly increasing 1-D array of length >= 3")
    if not (np.isclose(bp[0], -np.pi) and np.isclose(bp[-1], np.pi)):
        raise ValueError("breakpoints must start at -pi and end at pi")
    n = bp.size - 1
    h = np.diff(bp)
    # Gram matrix of the periodic hat functions (mass matrix of linear elements).
    gram = np.zeros((n, n))
    rhs_s = np.zeros(n)
    rhs_c = np.zeros(n)
    for i in range(n):
        a, b = bp[i], bp[i + 1]
        j, k = i, (i + 1) % n
        gram[j, j] += h[i] / 3
        gram[k, k] += h[i] / 3
        gram[j, k] += h[i] / 6
        gram[k, j] += h[i] / 6
        rhs_s[j] += np.cos(a) - (np.sin(b) - np.sin(a)) / h[i]
        rhs_s[k] += -np.cos(b) + (np.sin(b) - np.sin(a)) / h[i]
        rhs_c[j] += -np.sin(a) - (np.cos(b) - np.cos(a)) / h[i]
        rhs_c[k] += np.sin(b) + (np.cos(b) - np.cos(a)) / h[i]
    zs = np.linalg.solve(gram, rhs_s)
    zc = np.linalg.solve(gram, rhs_c)
    zs_all = np.r_[zs, zs[0]]
    zc_all = np.r_[zc, zc[0]]
    return PwaHeading(
        breakpoints_rad=tuple(bp.tolist()),
        sin_values=tuple(zs_all.tolist()),
        cos_values=tuple(zc_all.tolist()),
        objective=integrated_squared_error(bp, zs_all, zc_all),
    )


_TABLE_BP = (-np.pi, -2.5294, -1.8890, -1.1237, -0.3644, 0.4518, 1.2651, 2.2449, np.pi)
# Printed as (cos, sin) pairs -- see the module docstring.
_TABLE_COS = (-0.9942, -0.8520, -0.3232, 0.4517, 0.9798, 0.9497, 0.3198, -0.6850, -0.9942)
_TABLE_SIN = (0.0012, -0.5945, -0.9824, -0.9477, -0.3733, 0.4635, 0.9946, 0.8505, 0.0012)

TABLE_2_1 = PwaHeading(
    breakpoints_rad=_TABLE_BP,
    sin_values=_TABLE_SIN,
    cos_values=_TABLE_COS,
    objective=integrated_squared_error(_TABLE_BP, _TABLE_SIN, _TABLE_COS),
)
"""The thesis' Table 2.1 as printed (objective 7.113e-3; not a minimizer of 2.8)."""

_OPT_R = 1.05238686203824  # radius of the optimal knot values (computed by hybridize())
_OPT_BP = tuple(float(v) for v in np.linspace(-np.pi, np.pi, 9))

OPTIMAL_8 = PwaHeading(
    breakpoints_rad=_OPT_BP,
    sin_values=tuple(float(_OPT_R * np.sin(v)) for v in _OPT_BP),
    cos_values=tuple(float(_OPT_R * np.cos(v)) for v in _OPT_BP),
    objective=integrated_squared_error(
        _OPT_BP,
        tuple(_OPT_R * np.sin(v) for v in _OPT_BP),
        tuple(_OPT_R * np.cos(v) for v in _OPT_BP),
    ),
)
"""Optimum of (2.8) for n = 8 as computed by :func:`hybridize` (objective 3.8332e-3)."""

# Optimum of (2.8) with the knot values bounded to [-1, 1] (value_bound=1.0), in the
# orientation of Table 2.1 (its mirror image phi -> -phi is equally optimal). Computed by
# hybridize(HybridizationOptions(value_bound=1.0)); four knot values sit on the bound.
_BOX_BP = (
    -np.pi, -2.5566040864, -1.8527354073, -1.0947829404, -0.3135352107,
    0.4942073277, 1.2923653413, 2.2466265055, np.pi,
)
_BOX_SIN = (
    0.0037542615, -0.5746203463, -1.0, -0.9349406163, -0.3250671112,
    0.5033730510, 1.0, 0.8470963684, 0.0037542615,
)
_BOX_COS = (
    -1.0, -0.8692623804, -0.2899281457, 0.4814277083, 1.0,
    0.9292627117, 0.2915192105, -0.6851807511, -1.0,
)

BOXED_8 = PwaHeading(
    breakpoints_rad=_BOX_BP,
    sin_values=_BOX_SIN,
    cos_values=_BOX_COS,
    objective=integrated_squared_error(_BOX_BP, _BOX_SIN, _BOX_COS),
)
"""Optimum of (2.8) with knot values in ``[-1, 1]`` (objective 6.4718e-3); the closest
formulation to Table 2.1 we found (within 0.051 rad / 0.048), see the module docstring."""
