"""Hybridized fixed-wing model for the MILP MPC (thesis 2.29-2.31, 4.9-4.12).

The airplane model (2.27) has state ``(x, y, z, phi, vz, omega)`` and input
``(uz, uomega)``; its only nonlinearity ``(cos phi, sin phi)`` is replaced by the
continuous PWA fit of :mod:`agents.control.hybridization` (8 partitions). That
gives the PWA system (2.31) with one affine model per partition ``S_i``, Euler
or exact discretization (the thesis prints both).

In the MILP (sec. 4.6.1), per prediction step ``k``:

* wrap binaries ``dphi1 = 1 <=> phi >= pi`` and ``dphi2 = 1 <=> phi < -pi``
  (4.12) and the wrapped heading ``phi~ = phi - 2 pi dphi1 + 2 pi dphi2``;
* partition binaries ``delta_i = 1 => phi~ in S_i`` with ``sum_i delta_i = 1``
  (4.9, 4.10; the partitions tile ``[-pi, pi]`` so the reverse direction of 4.9
  follows, up to ties at shared breakpoints);
* the update (4.11) ``x+ = sum_i delta_i (A_i x + B_i u + a_i)``. Only the x/y
  rows depend on ``i``, and there they are ``s m^i q + s c^i dt`` with the
  linear expression ``q = dt phi~ (+ dt^2/2 omega + dt^3/6 uomega, exact)``, so
  the products ``p_i = delta_i q`` are modelled once with (2.18) and shared by
  the x and y rows.

The heading state itself is not wrapped inside the horizon (it is continuous);
the plant wraps it between steps. One wrap suffices while the heading stays in
``[-3 pi, 3 pi)``, i.e. ``N dt omega_max < 2 pi`` (checked).
"""

from __future__ import annotations

import functools
import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Literal, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from agents.control.dynamics import VehicleVars, reachable_bounds
from agents.control.hybridization import OPTIMAL_8, PwaHeading
from agents.control.milp import Milp
from agents.vehicles.models import FixedWingSpec

if TYPE_CHECKING:
    from agents.control.dynamics import VehicleModel
    from agents.control.mpc import VehicleView
    from agents.control.problem import SubsystemProblem

__all__ = [
    "Discretization",
    "FixedWing",
    "FixedWingSafety",
    "add_safety_envelope",
    "add_encounter_separation",
    "joint_maneuver",
    "lag_response",
    "lead_command",
    "lead_compensated_setpoint",
    "turn_lookahead_s",
    "turn_excursion",
    "excursion_value",
    "excursion_plane",
    "recovery_sense",
    "maneuver_penalty",
    "pwa_matrices",
    "wrap_heading",
    "step_pwa",
    "step_nonlinear",
    "simulate_pwa",
    "simulate_nonlinear",
    "add_fixed_wing",
    "build_fixed_wing_pair_problem",
]

Discretization = Literal["exact", "euler"]
Formulation = Literal["hull", "bigm"]
FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

_TWO_PI = 2.0 * math.pi


def wrap_heading(phi_rad: ArrayLike) -> FloatArray:
    """Wrap headings to ``[-pi, pi)`` [rad]."""
    return np.asarray((np.asarray(phi_rad, dtype=float) + math.pi) % _TWO_PI - math.pi)


def pwa_matrices(
    spec: FixedWingSpec,
    dt_s: float,
    *,
    discretization: Discretization = "exact",
    heading: PwaHeading = OPTIMAL_8,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The discrete PWA system (2.31): ``x+ = A[i] x + B[i] u + a[i]`` if ``phi in S_i``.

    Args:
        spec: fixed-wing limits and speed.
        dt_s: step [s].
        discretization: ``"exact"`` (zero-order hold of 2.30) or ``"euler"``.
        heading: the PWA fit of (sin, cos) (default: the optimum of 2.8).

    Returns:
        ``A (n, 6, 6)``, ``B (n, 6, 2)``, ``a (n, 6)`` for the ``n`` partitions.
    """
    if not (math.isfinite(dt_s) and dt_s > 0):
        raise ValueError(f"dt_s must be > 0, got {dt_s}")
    if discretization not in ("exact", "euler"):
        raise ValueError(f"discretization must be 'exact' or 'euler', got {discretization!r}")
    m_sin, c_sin, m_cos, c_cos = heading.slopes_offsets()
    n = heading.n_partitions
    s = spec.speed_m_s
    a_mat = np.tile(np.eye(6), (n, 1, 1))
    b_mat = np.zeros((n, 6, 2))
    off = np.zeros((n, 6))
    a_mat[:, 0, 3] = dt_s * s * m_cos
    a_mat[:, 1, 3] = dt_s * s * m_sin
    a_mat[:, 2, 4] = dt_s
    a_mat[:, 3, 5] = dt_s
    b_mat[:, 4, 0] = dt_s
    b_mat[:, 5, 1] = dt_s
    off[:, 0] = dt_s * s * c_cos
    off[:, 1] = dt_s * s * c_sin
    if discretization == "exact":
        a_mat[:, 0, 5] = dt_s**2 / 2 * s * m_cos
        a_mat[:, 1, 5] = dt_s**2 / 2 * s * m_sin
        b_mat[:, 0, 1] = dt_s**3 / 6 * s * m_cos
        b_mat[:, 1, 1] = dt_s**3 / 6 * s * m_sin
        b_mat[:, 2, 0] = dt_s**2 / 2
        b_mat[:, 3, 1] = dt_s**2 / 2
    return a_mat, b_mat, off


def step_pwa(
    spec: FixedWingSpec,
    x: ArrayLike,
    u: ArrayLike,
    dt_s: float,
    *,
    discretization: Discretization = "exact",
    heading: PwaHeading = OPTIMAL_8,
) -> FloatArray:
    """One step of the PWA model (2.31); the heading is wrapped before and after."""
    xv = np.array(x, dtype=float).reshape(6)
    uv = np.asarray(u, dtype=float).reshape(2)
    xv[3] = float(wrap_heading(xv[3]))
    a_mat, b_mat, off = pwa_matrices(spec, dt_s, discretization=discretization, heading=heading)
    i = int(heading.partition_of(xv[3]))
    nxt = a_mat[i] @ xv + b_mat[i] @ uv + off[i]
    nxt[3] = float(wrap_heading(nxt[3]))
    return nxt


def step_nonlinear(
    spec: FixedWingSpec, x: ArrayLike, u: ArrayLike, dt_s: float, *, substeps: int = 32
) -> FloatArray:
    """One zero-order-hold step of the smooth model (2.27), RK4 with ``substeps``.

    The heading is integrated exactly (it is a polynomial in time); only the
    x/y quadrature uses RK4. The result's heading is wrapped to ``[-pi, pi)``.
    """
    xv = np.asarray(x, dtype=float).reshape(6)
    uz, uw = np.asarray(u, dtype=float).reshape(2)
    s = spec.speed_m_s
    phi0, w0 = xv[3], xv[5]
    h = dt_s / substeps
    px, py = xv[0], xv[1]
    for j in range(substeps):
        t = j * h
        p = [phi0 + w0 * tt + 0.5 * uw * tt * tt for tt in (t, t + h / 2, t + h)]
        # RK4 on a right-hand side that depends on time only = Simpson's rule.
        px += h / 6 * s * (math.cos(p[0]) + 4 * math.cos(p[1]) + math.cos(p[2]))
        py += h / 6 * s * (math.sin(p[0]) + 4 * math.sin(p[1]) + math.sin(p[2]))
    return np.array([
        px,
        py,
        xv[2] + xv[4] * dt_s + 0.5 * uz * dt_s**2,
        float(wrap_heading(phi0 + w0 * dt_s + 0.5 * uw * dt_s**2)),
        xv[4] + uz * dt_s,
        w0 + uw * dt_s,
    ])


def simulate_pwa(spec: FixedWingSpec, x0: ArrayLike, controls: ArrayLike, dt_s: float, *,
                 discretization: Discretization = "exact",
                 heading: PwaHeading = OPTIMAL_8) -> FloatArray:
    """Roll the PWA model forward; returns states ``(N + 1, 6)``."""
    u = np.asarray(controls, dtype=float).reshape(-1, 2)
    xs = np.empty((u.shape[0] + 1, 6))
    xs[0] = np.asarray(x0, dtype=float).reshape(6)
    for k in range(u.shape[0]):
        xs[k + 1] = step_pwa(spec, xs[k], u[k], dt_s, discretization=discretization,
                             heading=heading)
    return xs


def simulate_nonlinear(spec: FixedWingSpec, x0: ArrayLike, controls: ArrayLike,
                       dt_s: float) -> FloatArray:
    """Roll the smooth model (2.27) forward; returns states ``(N + 1, 6)``."""
    u = np.asarray(controls, dtype=float).reshape(-1, 2)
    xs = np.empty((u.shape[0] + 1, 6))
    xs[0] = np.asarray(x0, dtype=float).reshape(6)
    for k in range(u.shape[0]):
        xs[k + 1] = step_nonlinear(spec, xs[k], u[k], dt_s)
    return xs


def _step_bound(spec: FixedWingSpec, dt_s: float, heading: PwaHeading,
                discretization: Discretization) -> tuple[float, float]:
    """Bounds on one step's |dx|, |dy| under the PWA model and the limits."""
    m_sin, _, m_cos, _ = heading.slopes_offsets()
    s = spec.speed_m_s
    extra = 0.0
    if discretization == "exact":
        extra = dt_s**2 / 2 * spec.omega_max_rad_s + dt_s**3 / 6 * spec.uomega_max_rad_s2
    # On S_i the fit is a chord, so |fit| <= max |knot value| inside S_i; the
    # exact terms may extrapolate the chord by |m| * extra.
    zc_max = float(np.max(np.abs(heading.cos_values)))
    zs_max = float(np.max(np.abs(heading.sin_values)))
    bx = s * (dt_s * zc_max + float(np.max(np.abs(m_cos))) * extra)
    by = s * (dt_s * zs_max + float(np.max(np.abs(m_sin))) * extra)
    return bx, by


def add_fixed_wing(
    milp: Milp,
    *,
    spec: FixedWingSpec,
    horizon: int,
    dt_s: float,
    x0: ArrayLike,
    discretization: Discretization = "exact",
    heading: PwaHeading = OPTIMAL_8,
    pos_lb: ArrayLike | None = None,
    pos_ub: ArrayLike | None = None,
    formulation: Formulation = "hull",
    name: str = "fw",
) -> VehicleVars:
    """Add one fixed-wing vehicle's PWA dynamics (2.31, 4.9-4.12) to ``milp``.

    Two equivalent formulations (same feasible trajectories):

    * ``"bigm"`` -- the thesis' literal model: wrap binaries (4.12) by Big-M
      equivalences, partition implications (4.9) by Big-M, and the products
      ``delta_i q`` of (4.11) by (2.18).
    * ``"hull"`` (default) -- the convex-hull (disaggregated) form of the same
      disjunction: the unwrapped heading range of each step is tiled by the
      partitions and their copies shifted by +-2 pi (the wrap of 4.12 is the
      choice of a shifted copy), ``phi = sum_j lambda_j`` with
      ``lo_j delta_j <= lambda_j <= hi_j delta_j``, and likewise ``omega``,
      ``uomega`` for the exact discretization. Its LP relaxation is the
      tightest possible, which HiGHS needs: on the head-on pair of
      :func:`build_fixed_wing_pair_problem` the Big-M form finds no incumbent
      in 20 s. ``delta`` and ``wrap`` are then reported as sums of the copies'
      binaries (continuous columns that are integral at every solution).

    Args:
        milp: the model to extend.
        spec: limits (|vz|, |omega|, |uz|, |uomega|) and speed.
        horizon: prediction horizon ``N`` (steps).
        dt_s: step [s].
        x0: initial state ``(x, y, z, phi, vz, omega)``; ``phi`` is wrapped to
            ``[-pi, pi)`` first; rates outside their limits are clipped.
        discretization: ``"exact"`` or ``"euler"`` (2.31).
        heading: the PWA fit (default: the optimum of 2.8).
        pos_lb, pos_ub: optional domain box [m], shape ``(3,)``, for steps
            ``k >= 1`` (an axis whose reachable interval misses the box keeps
            the reachable bounds, so the model stays feasible).
        formulation: ``"hull"`` or ``"bigm"`` (see above).
        name: prefix for the column names kept in ``milp.names``.

    Returns:
        The vehicle's columns: ``pos (N+1, 3)``, ``vel = None`` (no Cartesian
        velocity state), ``ctrl = effort = (uz, uomega) (N, 2)`` and in
        ``extra``: ``state (N+1, 6)``, ``heading (N+1,)`` (unwrapped) [rad],
        ``rates (N+1, 2)`` = ``(vz, omega)``, ``delta (N, n)`` partition
        binaries (4.9), ``wrap (N, 2)`` binaries (4.12), ``products (N, n)``
        (``-1`` where a partition is unreachable); for ``"hull"`` also
        ``copy_bin (J,)``, the binaries of the partition copies, and
        ``copy_key (J, 3)``, their ``(step, partition, shift)`` (shift in
        ``{-1, 0, 1}`` turns of 2 pi), e.g. for :func:`copy_binaries`.

    Raises:
        ValueError: for a horizon too long for a single heading wrap.
    """
    n_steps = int(horizon)
    if n_steps < 1:
        raise ValueError(f"horizon must be >= 1, got {horizon}")
    if not (math.isfinite(dt_s) and dt_s > 0):
        raise ValueError(f"dt_s must be > 0, got {dt_s}")
    xi = np.array(x0, dtype=float).reshape(6)
    if not np.all(np.isfinite(xi)):
        raise ValueError("x0 must be finite")
    xi[3] = float(wrap_heading(xi[3]))
    xi[4] = float(np.clip(xi[4], -spec.vz_max_m_s, spec.vz_max_m_s))
    xi[5] = float(np.clip(xi[5], -spec.omega_max_rad_s, spec.omega_max_rad_s))
    turn = n_steps * dt_s * spec.omega_max_rad_s
    if turn >= 2 * math.pi:
        raise ValueError("horizon * dt * omega_max >= 2 pi: one heading wrap is not enough")
    k = np.arange(n_steps + 1, dtype=float)
    bx, by = _step_bound(spec, dt_s, heading, discretization)
    lb = np.empty((n_steps + 1, 6))
    ub = np.empty((n_steps + 1, 6))
    lb[:, 0], ub[:, 0] = xi[0] - k * bx, xi[0] + k * bx
    lb[:, 1], ub[:, 1] = xi[1] - k * by, xi[1] + k * by
    # (z, vz) and (phi, omega) are box-limited double integrators: exact intervals.
    z_lo, z_hi, vz_lo, vz_hi = reachable_bounds(
        xi[[2, 4]], horizon=n_steps, dt_s=dt_s, v_max=[spec.vz_max_m_s],
        u_max=[spec.uz_max_m_s2], discretization=discretization)
    p_lo, p_hi, w_lo, w_hi = reachable_bounds(
        xi[[3, 5]], horizon=n_steps, dt_s=dt_s, v_max=[spec.omega_max_rad_s],
        u_max=[spec.uomega_max_rad_s2], discretization=discretization)
    lb[:, 2], ub[:, 2] = z_lo[:, 0], z_hi[:, 0]
    if pos_lb is not None or pos_ub is not None:
        dlo = np.broadcast_to(np.asarray(-np.inf if pos_lb is None else pos_lb, float), (3,))
        dhi = np.broadcast_to(np.asarray(np.inf if pos_ub is None else pos_ub, float), (3,))
        lo = np.maximum(lb[1:, :3], dlo)
        hi = np.minimum(ub[1:, :3], dhi)
        ok = lo <= hi
        lb[1:, :3] = np.where(ok, lo, lb[1:, :3])
        ub[1:, :3] = np.where(ok, hi, ub[1:, :3])
    lb[:, 3], ub[:, 3] = p_lo[:, 0], p_hi[:, 0]
    lb[:, 4], ub[:, 4] = vz_lo[:, 0], vz_hi[:, 0]
    lb[:, 5], ub[:, 5] = w_lo[:, 0], w_hi[:, 0]
    lb[0], ub[0] = xi, xi
    state = milp.add_vars((n_steps + 1, 6), lb=lb, ub=ub, name=f"{name}.state")
    u_hi = np.array([spec.uz_max_m_s2, spec.uomega_max_rad_s2])
    inputs = milp.add_vars((n_steps, 2), lb=-u_hi, ub=u_hi, name=f"{name}.u")

    copies: dict[str, IntArray] = {}
    if formulation == "hull":
        delta, wrap, products = _hull_xy_rows(
            milp, state, inputs, lb, ub, spec=spec, dt_s=dt_s, heading=heading,
            discretization=discretization, copies=copies)
    elif formulation == "bigm":
        delta, wrap, products = _bigm_xy_rows(
            milp, state, inputs, lb, ub, spec=spec, dt_s=dt_s, heading=heading,
            discretization=discretization)
    else:
        raise ValueError(f"formulation must be 'hull' or 'bigm', got {formulation!r}")
    _linear_rows(milp, state, inputs, dt_s=dt_s, discretization=discretization)
    return VehicleVars(
        kind="fixed_wing",
        pos=state[:, 0:3],
        vel=None,
        ctrl=inputs,
        effort=inputs,
        extra={
            "state": state,
            "heading": state[:, 3],
            "rates": state[:, 4:6],
            "delta": delta,
            "wrap": wrap,
            "products": products,
            **copies,
        },
    )


def _bigm_xy_rows(milp: Milp, state: IntArray, inputs: IntArray, lb: FloatArray,
                  ub: FloatArray, *, spec: FixedWingSpec, dt_s: float, heading: PwaHeading,
                  discretization: Discretization) -> tuple[IntArray, IntArray, IntArray]:
    """The thesis' Big-M model of (4.9)-(4.12); returns ``(delta, wrap, products)``."""
    n_steps = inputs.shape[0]
    n_part = heading.n_partitions
    bp = np.asarray(heading.breakpoints_rad, dtype=float)
    m_sin, c_sin, m_cos, c_cos = heading.slopes_offsets()
    s = spec.speed_m_s
    phi = state[:-1, 3]
    # Wrap binaries (4.12); a wrap is impossible when the heading box excludes it.
    w_ub = np.stack([ub[:-1, 3] >= math.pi, lb[:-1, 3] < -math.pi], axis=1).astype(float)
    wrap = milp.add_vars((n_steps, 2), binary=True, ub=w_ub)
    need1 = w_ub[:, 0] > 0
    if np.any(need1):  # dphi1 = 1 <=> pi - phi <= 0
        milp.add_equivalence(wrap[need1, 0], phi[need1, None], -1.0, const=math.pi)
    need2 = w_ub[:, 1] > 0
    if np.any(need2):  # dphi2 = 1 <=> phi + pi + eps <= 0  (phi < -pi)
        milp.add_equivalence(wrap[need2, 1], phi[need2, None], 1.0, const=math.pi + 1e-6)
    # phi~ = phi - 2 pi dphi1 + 2 pi dphi2 as (idx, coefs)
    wr_idx = np.stack([phi, wrap[:, 0], wrap[:, 1]], axis=1)
    wr_coef = np.array([1.0, -_TWO_PI, _TWO_PI])

    # Partition binaries (4.9, 4.10). A partition the wrapped heading cannot
    # reach in the step's box is fixed to 0.
    # The wrapped heading lies in [max(lb, -pi), min(ub, pi)], plus [-pi, ub - 2 pi]
    # if it can wrap down and [lb + 2 pi, pi] if it can wrap up.
    lo_h, hi_h = lb[:-1, 3, None], ub[:-1, 3, None]
    seg_lo, seg_hi = bp[None, :-1], bp[None, 1:]
    reach = (seg_hi >= np.maximum(lo_h, -math.pi)) & (seg_lo <= np.minimum(hi_h, math.pi))
    reach |= (w_ub[:, 0, None] > 0) & (seg_lo <= hi_h - _TWO_PI)
    reach |= (w_ub[:, 1, None] > 0) & (seg_hi >= lo_h + _TWO_PI)
    delta = milp.add_vars((n_steps, n_part), binary=True, ub=reach.astype(float))
    milp.add_rows(delta, 1.0, lb=1.0, ub=1.0)
    rows_k, rows_i = np.nonzero(reach)
    # delta_i = 1 => phi~ - phi_u^i <= 0  and  phi_l^i - phi~ <= 0
    milp.add_implication(delta[rows_k, rows_i], wr_idx[rows_k], wr_coef, const=-bp[rows_i + 1])
    milp.add_implication(delta[rows_k, rows_i], wr_idx[rows_k], -wr_coef, const=bp[rows_i])

    # q = dt phi~ (+ dt^2/2 omega + dt^3/6 uomega for the exact discretization)
    if discretization == "exact":
        q_idx = np.concatenate([wr_idx, state[:-1, 5, None], inputs[:, 1, None]], axis=1)
        q_coef = np.r_[dt_s * wr_coef, dt_s**2 / 2, dt_s**3 / 6]
    elif discretization == "euler":
        q_idx = wr_idx
        q_coef = dt_s * wr_coef
    else:
        raise ValueError(f"discretization must be 'exact' or 'euler', got {discretization!r}")
    products = np.zeros((n_steps, n_part), dtype=np.int64) - 1
    for i in range(n_part):
        ks = np.nonzero(reach[:, i])[0]
        if ks.size:
            products[ks, i] = milp.add_product(delta[ks, i], q_idx[ks], q_coef)

    # Dynamics (4.11): x/y rows through the products, the rest is linear.
    for axis, m_ax, c_ax in ((0, m_cos, c_cos), (1, m_sin, c_sin)):
        for kk in range(n_steps):
            parts = np.nonzero(reach[kk])[0]
            row_idx = np.r_[state[kk + 1, axis], state[kk, axis], products[kk, parts],
                            delta[kk, parts]]
            row_coef = np.r_[1.0, -1.0, -s * m_ax[parts], -s * dt_s * c_ax[parts]]
            milp.add_rows(row_idx, row_coef, lb=0.0, ub=0.0)
    return delta, wrap, products


def _linear_rows(milp: Milp, state: IntArray, inputs: IntArray, *, dt_s: float,
                 discretization: Discretization) -> None:
    """Rows of the partition-independent states z, phi, vz, omega."""
    n_steps = inputs.shape[0]
    ones = np.ones(n_steps)
    if discretization == "exact":
        h2 = dt_s**2 / 2
        # z+ = z + dt vz + dt^2/2 uz ; phi+ = phi + dt omega + dt^2/2 uomega
        for pos_i, rate_i, u_i in ((2, 4, 0), (3, 5, 1)):
            milp.add_rows(
                np.stack([state[1:, pos_i], state[:-1, pos_i], state[:-1, rate_i],
                          inputs[:, u_i]], axis=1),
                np.array([1.0, -1.0, -dt_s, -h2]), lb=0.0 * ones, ub=0.0 * ones)
    else:
        for pos_i, rate_i in ((2, 4), (3, 5)):
            milp.add_rows(
                np.stack([state[1:, pos_i], state[:-1, pos_i], state[:-1, rate_i]], axis=1),
                np.array([1.0, -1.0, -dt_s]), lb=0.0 * ones, ub=0.0 * ones)
    for rate_i, u_i in ((4, 0), (5, 1)):
        milp.add_rows(np.stack([state[1:, rate_i], state[:-1, rate_i], inputs[:, u_i]], axis=1),
                      np.array([1.0, -1.0, -dt_s]), lb=0.0 * ones, ub=0.0 * ones)


def _padded(rows: list[tuple[list[int], list[float]]], filler: int) -> tuple[IntArray, FloatArray]:
    """Ragged rows -> rectangular ``(idx, coefs)``; padding has coefficient 0 (dropped)."""
    width = max(len(r[0]) for r in rows)
    idx = np.full((len(rows), width), filler, dtype=np.int64)
    cof = np.zeros((len(rows), width))
    for n, (i, c) in enumerate(rows):
        idx[n, : len(i)] = i
        cof[n, : len(c)] = c
    return idx, cof


def _hull_xy_rows(milp: Milp, state: IntArray, inputs: IntArray, lb: FloatArray,
                  ub: FloatArray, *, spec: FixedWingSpec, dt_s: float, heading: PwaHeading,
                  discretization: Discretization,
                  copies: dict[str, IntArray] | None = None,
                  ) -> tuple[IntArray, IntArray, IntArray]:
    """Convex-hull model of (4.9)-(4.12); returns ``(delta, wrap, lambda)``
    (and fills ``copies`` with ``copy_bin``, ``copy_key``, if given).

    ``delta (N, n)`` and ``wrap (N, 2)`` are continuous aggregates of the copy
    binaries; ``lambda (N, n)`` holds, per partition, the column of its
    unshifted copy's heading share (``-1`` if that copy is unreachable).
    """
    n_steps = inputs.shape[0]
    n_part = heading.n_partitions
    bp = np.asarray(heading.breakpoints_rad, dtype=float)
    m_sin, c_sin, m_cos, c_cos = heading.slopes_offsets()
    s = spec.speed_m_s
    exact = discretization == "exact"
    uw_max = spec.uomega_max_rad_s2
    # every (step, partition, shift) whose shifted partition meets the heading box
    kk, ii, nn = [], [], []
    for k in range(n_steps):
        lo, hi = lb[k, 3], ub[k, 3]
        for n in (-1, 0, 1):
            for i in range(n_part):
                if bp[i + 1] + _TWO_PI * n >= lo and bp[i] + _TWO_PI * n <= hi:
                    kk.append(k)
                    ii.append(i)
                    nn.append(n)
    k_j = np.asarray(kk, dtype=np.int64)
    i_j = np.asarray(ii, dtype=np.int64)
    n_j = np.asarray(nn, dtype=float)
    if np.unique(k_j).size != n_steps:
        raise ValueError("a heading range covers no partition (non-finite state?)")
    nj = k_j.size
    a = np.maximum(bp[i_j] + _TWO_PI * n_j, lb[k_j, 3])
    b = np.minimum(bp[i_j + 1] + _TWO_PI * n_j, ub[k_j, 3])
    dj = milp.add_vars(nj, binary=True)
    if copies is not None:
        copies["copy_bin"] = dj
        copies["copy_key"] = np.stack([k_j, i_j, n_j.astype(np.int64)], axis=1)
    lam = milp.add_vars(nj, lb=np.minimum(a, 0.0), ub=np.maximum(b, 0.0))
    shares = [(lam, a, b, state[k_j, 3])]
    q_coef = [dt_s]
    if exact:
        om_lo, om_hi = lb[k_j, 5], ub[k_j, 5]
        om = milp.add_vars(nj, lb=np.minimum(om_lo, 0.0), ub=np.maximum(om_hi, 0.0))
        uw = milp.add_vars(nj, lb=-uw_max, ub=uw_max)
        shares += [(om, om_lo, om_hi, state[k_j, 5]),
                   (uw, np.full(nj, -uw_max), np.full(nj, uw_max), inputs[k_j, 1])]
        q_coef += [dt_s**2 / 2, dt_s**3 / 6]
    ones = np.ones(nj)
    for cols, lo_v, hi_v, _ in shares:  # lo delta <= share <= hi delta
        pair = np.stack([cols, dj], axis=1)
        milp.add_rows(pair, np.stack([ones, -lo_v], axis=1), lb=0.0)
        milp.add_rows(pair, np.stack([ones, -hi_v], axis=1), ub=0.0)
    by_step = [np.nonzero(k_j == k)[0] for k in range(n_steps)]
    one_rows = [(dj[j].tolist(), [1.0] * j.size) for j in by_step]
    idx, cof = _padded(one_rows, int(dj[0]))
    milp.add_rows(idx, cof, lb=1.0, ub=1.0)  # (4.10)
    for cols, _, _, total in shares:  # total = sum of the shares
        rows = [([int(total[j[0]])] + cols[j].tolist(), [1.0] + [-1.0] * j.size)
                for j in by_step]
        idx, cof = _padded(rows, int(dj[0]))
        milp.add_rows(idx, cof, lb=0.0, ub=0.0)
    # aggregates: delta_i = sum of the copies of i; wrap = copies shifted by -+ 2 pi
    delta = milp.add_vars((n_steps, n_part), lb=0.0, ub=1.0)
    wrap = milp.add_vars((n_steps, 2), lb=0.0, ub=1.0)
    agg = []
    for k in range(n_steps):
        j = by_step[k]
        for i in range(n_part):
            sel = dj[j[i_j[j] == i]]
            agg.append(([int(delta[k, i])] + sel.tolist(), [1.0] + [-1.0] * sel.size))
        for col, shift in ((0, 1.0), (1, -1.0)):
            sel = dj[j[n_j[j] == shift]]
            agg.append(([int(wrap[k, col])] + sel.tolist(), [1.0] + [-1.0] * sel.size))
    idx, cof = _padded(agg, int(dj[0]))
    milp.add_rows(idx, cof, lb=0.0, ub=0.0)
    # (4.11) for x and y: x+ = x + s sum_j [m_j q_j + dt c_j delta_j]
    for axis, m_ax, c_ax in ((0, m_cos, c_cos), (1, m_sin, c_sin)):
        mj = m_ax[i_j]
        cj = c_ax[i_j] - _TWO_PI * n_j * mj  # f(phi) = f(phi - 2 pi n) on a shifted copy
        rows = []
        for k in range(n_steps):
            j = by_step[k]
            ids = [int(state[k + 1, axis]), int(state[k, axis])]
            cfs = [1.0, -1.0]
            for (cols, _, _, _), qc in zip(shares, q_coef):
                ids += cols[j].tolist()
                cfs += (-s * qc * mj[j]).tolist()
            ids += dj[j].tolist()
            cfs += (-s * dt_s * cj[j]).tolist()
            rows.append((ids, cfs))
        idx, cof = _padded(rows, int(dj[0]))
        milp.add_rows(idx, cof, lb=0.0, ub=0.0)
    lam_out = np.full((n_steps, n_part), -1, dtype=np.int64)
    zero = n_j == 0
    lam_out[k_j[zero], i_j[zero]] = lam[zero]
    return delta, wrap, lam_out


@dataclass(frozen=True)
class FixedWing:
    """Fixed-wing :class:`~agents.control.dynamics.VehicleModel` (PWA 2.31, 3D).

    State ``x0 = (x, y, z, phi, vz, omega)`` [m, m, m, rad, m/s, rad/s]; input
    ``(uz, uomega)`` [m/s^2, rad/s^2].

    Attributes:
        spec: limits and forward speed (Table 3.1 defaults).
        discretization: ``"exact"`` or ``"euler"`` (2.31).
        heading: PWA fit of (sin, cos) (default: the optimum of 2.8;
            ``hybridization.TABLE_2_1`` for the thesis' printed table).
        kind: vehicle kind label.
    """

    spec: FixedWingSpec = field(default_factory=FixedWingSpec)
    discretization: Discretization = "exact"
    heading: PwaHeading = OPTIMAL_8
    formulation: Formulation = "hull"
    kind: str = "fixed_wing"
    safety: FixedWingSafety | None = field(default_factory=lambda: FixedWingSafety())

    @property
    def dim(self) -> int:
        """Spatial dimension (always 3)."""
        return 3

    def step(self, x: ArrayLike, u: ArrayLike, dt_s: float) -> FloatArray:
        """One step of the PWA model (numpy), heading wrapped."""
        return step_pwa(self.spec, x, u, dt_s, discretization=self.discretization,
                        heading=self.heading)

    def add_to(self, milp: Milp, *, horizon: int, dt_s: float, x0: ArrayLike,
               pos_lb: ArrayLike | None = None,
               pos_ub: ArrayLike | None = None) -> VehicleVars:
        """See :func:`add_fixed_wing`; with ``safety`` (the default) the domain
        box is not a hard bound but part of the soft :class:`FixedWingSafety`
        envelope (:func:`add_safety_envelope`)."""
        if self.safety is None:
            return add_fixed_wing(milp, spec=self.spec, horizon=horizon, dt_s=dt_s, x0=x0,
                                  discretization=self.discretization, heading=self.heading,
                                  pos_lb=pos_lb, pos_ub=pos_ub, formulation=self.formulation,
                                  name=self.kind)
        vv = add_fixed_wing(milp, spec=self.spec, horizon=horizon, dt_s=dt_s, x0=x0,
                            discretization=self.discretization, heading=self.heading,
                            formulation=self.formulation, name=self.kind)
        add_safety_envelope(milp, vv, spec=self.spec, safety=self.safety, dt_s=dt_s,
                            pos_lb=pos_lb, pos_ub=pos_ub)
        return vv


def build_fixed_wing_pair_problem(
    rng: np.random.Generator | None = None,
    *,
    horizon: int = 10,
    dt_s: float = 1.0,
    d_col_m: float = 20.0,
    gap_m: float = 300.0,
    offset_m: float = 12.0,
    spec: FixedWingSpec | None = None,
    n_d: int = 8,
    waypoint_weight: float = 2.0,
    effort_weight: float = 1.0,
) -> SubsystemProblem:
    """Two fixed-wings on a near head-on course with hard collision avoidance (sec. 4.6.1).

    The two fly toward each other on parallel tracks ``offset_m`` apart
    laterally (12 m by default, closer than ``d_col_m``: without avoidance
    they would collide within the horizon), each following a waypoint beyond
    the other's start (q1 J1, eq. 4.6), with the hard collision avoidance
    (2.44-2.45) and an L1 control effort. An exactly head-on start is
    infeasible for Table 3.1 limits at this range: in the ~8 s to the
    encounter a wing can climb ~5 m and drift ~8 m sideways. ``rng``
    perturbs the geometry (offset 10-18 m, headings +-2 deg, altitude
    difference up to 3 m). For ``skyplume bench`` (key ``fixed_wing_pair``).

    Returns:
        The subsystem problem, ready to solve.
    """
    from agents.control.problem import SubsystemProblem
    from agents.control.terms.collision import add_collision_avoidance
    from agents.control.terms.effort import add_effort
    from agents.control.terms.waypoints import add_waypoints

    sp = spec or FixedWingSpec()
    if rng is None:
        off, dh1, dh2, dz = offset_m, 0.0, 0.0, 0.0
    else:
        off = float(rng.uniform(10.0, 18.0))
        dh1, dh2 = (float(v) for v in rng.uniform(-math.radians(2), math.radians(2), 2))
        dz = float(rng.uniform(-3.0, 3.0))
    x1 = np.array([-gap_m / 2, 0.0, 50.0, dh1, 0.0, 0.0])
    x2 = np.array([gap_m / 2, off, 50.0 + dz, math.pi + dh2, 0.0, 0.0])
    model = cast("VehicleModel", FixedWing(spec=sp))
    prob = SubsystemProblem.build([model, model], [x1, x2], horizon=horizon, dt_s=dt_s,
                                  n_d=n_d)
    wps = [np.array([gap_m, off, 50.0]), np.array([-gap_m, 0.0, 50.0 + dz])]
    add_waypoints(prob, wps, weight=waypoint_weight)
    add_collision_avoidance(prob, d_col_m=d_col_m, mode="hard")
    add_effort(prob, weight=effort_weight)
    return prob


def maneuvers(spec: FixedWingSpec, x0: ArrayLike, *, horizon: int, dt_s: float,
              discretization: Discretization = "exact", heading: PwaHeading = OPTIMAL_8,
              ) -> list[tuple[FloatArray, FloatArray]]:
    """A library of simple open-loop manoeuvres simulated with the PWA model.

    Per axis (climb ``uz``, turn ``uomega``): hold (drive the rate to 0, the
    fixed-wing "safe command"), or drive the rate to its positive or negative
    limit as fast as allowed and keep it -- 9 combinations. Used as separated
    MIP starts (the MILP's own model, so the trajectories are feasible in it).

    Returns:
        ``(inputs (N, 2), states (N + 1, 6))`` per manoeuvre (hold/hold first);
        the states' heading is *unwrapped* (continuous from the wrapped ``x0``
        heading), as the MILP's heading column.
    """
    a_mat, b_mat, off = pwa_matrices(spec, dt_s, discretization=discretization,
                                     heading=heading)
    x_init = np.array(x0, dtype=float).reshape(6)
    x_init[3] = float(wrap_heading(x_init[3]))
    x_init[4] = float(np.clip(x_init[4], -spec.vz_max_m_s, spec.vz_max_m_s))
    x_init[5] = float(np.clip(x_init[5], -spec.omega_max_rad_s, spec.omega_max_rad_s))
    u_max = np.array([spec.uz_max_m_s2, spec.uomega_max_rad_s2])
    r_max = np.array([spec.vz_max_m_s, spec.omega_max_rad_s])
    out = []
    for sz in (0, 1, -1):
        for sw in (0, 1, -1):
            sgn = np.array([sz, sw], dtype=float)
            x = x_init.copy()
            states = np.empty((horizon + 1, 6))
            inputs = np.empty((horizon, 2))
            states[0] = x
            for k in range(horizon):
                u = np.clip((sgn * r_max - x[4:6]) / dt_s, -u_max, u_max)
                xw = x.copy()
                xw[3] = float(wrap_heading(xw[3]))
                i = int(heading.partition_of(xw[3]))
                nxt = a_mat[i] @ xw + b_mat[i] @ u + off[i]
                nxt[3] = x[3] + (nxt[3] - xw[3])  # keep the heading unwrapped
                x = nxt
                inputs[k] = u
                states[k + 1] = x
            out.append((inputs, states))
    return out


def copy_binaries(extra: dict[str, IntArray], headings_rad: ArrayLike,
                  heading: PwaHeading = OPTIMAL_8) -> dict[int, float] | None:
    """Values of the hull formulation's copy binaries for a heading sequence.

    Args:
        extra: a vehicle's ``VehicleVars.extra`` (needs ``copy_bin``, ``copy_key``).
        headings_rad: unwrapped headings at steps ``0..N-1`` (more are ignored).
        heading: the PWA fit used by the model.

    Returns:
        ``{column: 0/1}`` for every copy binary, or ``None`` when a heading
        falls in no modelled copy (other formulation, bounds).
    """
    if "copy_bin" not in extra or "copy_key" not in extra:
        return None
    cols, key = extra["copy_bin"], extra["copy_key"]
    phi = np.asarray(headings_rad, dtype=float)
    n_steps = int(key[:, 0].max()) + 1 if key.size else 0
    vals = np.zeros(cols.size)
    for k in range(n_steps):
        ph = float(phi[k])
        wrapped = float(wrap_heading(ph))
        shift = int(round((ph - wrapped) / _TWO_PI))
        part = int(heading.partition_of(wrapped))
        hit = np.flatnonzero((key[:, 0] == k) & (key[:, 1] == part) & (key[:, 2] == shift))
        if hit.size != 1:
            return None
        vals[hit[0]] = 1.0
    return dict(zip(cols.tolist(), vals.tolist()))


# ------------------------------------------------------------ safety envelope
def turn_lookahead_s(spec: FixedWingSpec, *, lag_s: float = 1.5,
                     accel_factor: float = 1.0) -> float:
    """Forward travel time of a 90-degree turn from straight flight [s].

    The heading rate starts at 0 and grows at ``uomega_max`` up to
    ``omega_max``; the forward distance flown until the heading has turned by
    pi/2, divided by the speed, plus the autopilot's turn-rate lag ``lag_s``.
    A fixed-wing heading straight at a wall needs at least this much time x
    speed of room to turn away from it (Table 3.1: ~20.5 s, ~370 m; with
    ``accel_factor`` 0.5, the share of the turn acceleration a lagged plant
    realizes without :func:`lead_compensated_setpoint`, ~29 s).
    """
    h = 0.01
    phi = om = dist = 0.0
    while phi < math.pi / 2:
        om = min(om + accel_factor * spec.uomega_max_rad_s2 * h, spec.omega_max_rad_s)
        phi += om * h
        dist += math.cos(phi) * h
    return dist + lag_s


def turn_excursion(spec: FixedWingSpec, psi_rad: ArrayLike, omega_rad_s: ArrayLike, *,
                   accel_factor: float = 1.0, lag_s: float = 1.5, drift_m_s: float = 0.0,
                   step_s: float = 0.25, sense: float | None = None) -> FloatArray:
    """Advance [m] toward an edge of a fixed-wing that starts turning away now.

    ``psi_rad`` is the heading relative to the edge's outward normal (0: flying
    straight at it), ``omega_rad_s`` the current turn rate (same sense as the
    heading). The recovery manoeuvre holds the rate for ``lag_s`` (the
    autopilot's turn-rate lag), then drives it at ``accel_factor uomega_max``
    to ``+-omega_max`` (both senses tried) and circles there for one full turn;
    the result is the smaller, over the two senses, of the largest advance
    along the normal (>= 0), a drift of ``drift_m_s`` along the normal (wind
    the model does not have) included. With ``omega = 0``, ``psi = 0`` and no
    drift this is the forward travel of :func:`turn_lookahead_s`; turning at
    the limit it is the circle's extent ``R (1 - sin|psi|)``, ``R = s /
    omega_max``; flying away from the edge at a low rate, 0 (the circle it
    ramps into lies behind). ``sense`` +1 (counter-clockwise) or -1: that
    sense only. Vectorized over the broadcast shape.
    """
    psi_b, om_b = np.broadcast_arrays(np.asarray(psi_rad, float), np.asarray(omega_rad_s, float))
    shape = psi_b.shape
    psi0, om0 = psi_b.ravel(), np.clip(om_b.ravel(), -spec.omega_max_rad_s,
                                       spec.omega_max_rad_s)
    s, w_max = spec.speed_m_s, spec.omega_max_rad_s
    acc = accel_factor * spec.uomega_max_rad_s2
    best = np.full(psi0.shape, np.inf)
    for sgn in ((1.0, -1.0) if sense is None else (float(sense),)):
        target = sgn * w_max
        t_end = lag_s + np.abs(target - om0) / acc + _TWO_PI / w_max
        psi, om = psi0.copy(), om0.copy()
        adv = np.zeros_like(psi0)
        top = np.zeros_like(psi0)
        for i in range(int(math.ceil(float(t_end.max()) / step_s))):
            t = i * step_s
            om_next = om if t < lag_s else om + np.clip(target - om, -acc * step_s, acc * step_s)
            psi_mid = psi + 0.25 * (om + om_next) * step_s
            psi = psi + 0.5 * (om + om_next) * step_s
            om = om_next
            adv = adv + (s * np.cos(psi_mid) + drift_m_s) * step_s * (t < t_end)
            top = np.maximum(top, adv)
        best = np.minimum(best, top)
    return best.reshape(shape)


@functools.lru_cache(maxsize=16)
def _excursion_table(speed: float, omega_max: float, uomega_max: float, accel_factor: float,
                     lag_s: float, drift_m_s: float, sense: float
                     ) -> tuple[FloatArray, FloatArray, FloatArray]:
    """:func:`turn_excursion` on a grid: psi every 5 deg (periodic), omega in
    twentieths of ``omega_max``; ``(psi_grid, omega_grid, table (n_psi+1, n_om))``."""
    spec = FixedWingSpec(speed_m_s=speed, omega_max_rad_s=omega_max,
                         uomega_max_rad_s2=uomega_max)
    psi = np.radians(np.arange(-180.0, 180.1, 5.0))
    om = np.linspace(-omega_max, omega_max, 41)
    table = turn_excursion(spec, psi[:, None], om[None, :], accel_factor=accel_factor,
                           lag_s=lag_s, drift_m_s=drift_m_s, step_s=0.5, sense=sense)
    table[-1] = table[0]  # psi = +-180 deg
    return psi, om, table


def excursion_value(spec: FixedWingSpec, safety: FixedWingSafety, psi_rad: ArrayLike,
                    omega_rad_s: ArrayLike, sense: float | None = None) -> FloatArray:
    """:func:`turn_excursion` (turn ``sense``; ``None``: the better one) with the
    envelope's recovery accel factor, turn lag and drift, interpolated
    (bilinear) in a cached table (within ~5 % + 10 m)."""
    if sense is None:
        return np.minimum(excursion_value(spec, safety, psi_rad, omega_rad_s, 1.0),
                          excursion_value(spec, safety, psi_rad, omega_rad_s, -1.0))
    psi_g, om_g, tab = _excursion_table(
        float(spec.speed_m_s), float(spec.omega_max_rad_s), float(spec.uomega_max_rad_s2),
        float(safety.recovery_accel_factor), float(safety.turn_lag_s),
        float(safety.drift_m_s), 1.0 if sense > 0 else -1.0)
    psi = (np.asarray(psi_rad, float) + math.pi) % _TWO_PI - math.pi
    om = np.clip(np.asarray(omega_rad_s, float), om_g[0], om_g[-1])
    dp, do = psi_g[1] - psi_g[0], om_g[1] - om_g[0]
    i = np.clip(((psi - psi_g[0]) // dp).astype(np.int64), 0, psi_g.size - 2)
    j = np.clip(((om - om_g[0]) // do).astype(np.int64), 0, om_g.size - 2)
    a = (psi - psi_g[i]) / dp
    b = (om - om_g[j]) / do
    return np.asarray((1 - a) * (1 - b) * tab[i, j] + a * (1 - b) * tab[i + 1, j]
                      + (1 - a) * b * tab[i, j + 1] + a * b * tab[i + 1, j + 1])


def excursion_plane(spec: FixedWingSpec, safety: FixedWingSafety, psi_rad: ArrayLike,
                    omega_rad_s: ArrayLike, half_psi: ArrayLike, half_omega: ArrayLike,
                    sense: float | None = None) -> tuple[FloatArray, FloatArray, FloatArray]:
    """A plane ``E ~ c + g_psi (psi - psi_bar) + g_om (omega - omega_bar)`` over
    the box ``psi_bar +- half_psi``, ``omega_bar +- half_omega``: secant slopes
    through the box centre, ``c`` raised until the plane lies on or above
    :func:`excursion_value` at the 9 points of the box's 3 x 3 grid (a local
    derivative would be exploitable: ``E`` is steep near the switch between
    the two turn senses). Returns ``(c, g_psi, g_om)``, broadcast."""
    pb, ob, hp, ho = np.broadcast_arrays(*(np.asarray(v, float) for v in
                                           (psi_rad, omega_rad_s, half_psi, half_omega)))
    steps = np.array([-1.0, 0.0, 1.0])
    dpsi = hp[..., None, None] * steps[:, None]
    dom = ho[..., None, None] * steps[None, :]
    e = excursion_value(spec, safety, pb[..., None, None] + dpsi, ob[..., None, None] + dom,
                        sense)
    g_psi = (e[..., 2, 1] - e[..., 0, 1]) / (2.0 * hp)
    g_om = (e[..., 1, 2] - e[..., 1, 0]) / (2.0 * ho)
    c = np.max(e - g_psi[..., None, None] * dpsi - g_om[..., None, None] * dom, axis=(-2, -1))
    return c, g_psi, g_om


_EDGE_NORMALS = {(0, "ub"): 0.0, (0, "lb"): math.pi, (1, "ub"): math.pi / 2,
                 (1, "lb"): -math.pi / 2}
"""Outward normal angle of each domain side (axis, side)."""


@dataclass(frozen=True)
class FixedWingSafety:
    """Soft safety envelope of a fixed-wing plan (not in the thesis; see
    docs/numerics.md "Fixed-wing safety envelope").

    The MILP of sec. 4.6.1 bounds predicted positions only within the horizon,
    while a fixed-wing needs longer than the horizon to level off (12.5 s from
    a 2 m/s descent) or to turn around (~20 s, ~370 m, Table 3.1). The
    envelope asks the predicted states to be *recoverable* at every step
    ``k = 1..N``:

    * floor: ``z_k >= F`` and ``z_k + c_z v_z,k >= F`` with
      ``F = floor + floor_margin_m`` and ``c_z = vz_max / (2 uz_max) + lag_s``
      (the chord bound of the stopping distance ``v^2 / (2 uz_max)`` on
      ``[-vz_max, 0]`` plus the lag: both rows together are
      ``z_k + c_z min(v_z,k, 0) >= F``); the ceiling alike;
    * domain (x, y): ``p_k`` inside ``[lo, hi]`` and, per side with outward
      normal angle ``n``, the *recoverable* turn (``turn_rows="recoverable"``,
      default): ``p_k . n + E(phi_k - n, omega_k) <= bound`` with ``E`` =
      :func:`turn_excursion` (the advance of a turn away started now from the
      current turn rate, at ``accel_factor uomega_max`` to the limit, plus
      ``drift_m_s`` of unmodelled wind), linearized about the constant-rate
      extrapolation of the current state (:func:`excursion_plane`): a wing
      turning at the limit may sweep through the heading at an edge ``R`` from
      it, but winding the turn down near the edge costs. ``"linear"``: the
      older per-step velocity look-ahead ``p_k + T (p_k - p_k-1) / dt`` with
      ``T`` = :func:`turn_lookahead_s` (blind to the turn rate: near the edge
      the plan slowed its turn to push the heading at the edge past the
      horizon, and left the domain in a wind);
    * altitude hold: ``climb_weight * sum_k |v_z,k|`` (the waypoint distance
      is nearly flat in z when the waypoint is far, so nothing else prices a
      climb or a dive).

    Every row has its own slack >= 0 at ``weight`` per metre, so the model
    stays feasible from any state (a state already outside only pays).

    Attributes:
        floor_m: the ground [m] when no domain box is given.
        floor_margin_m: clearance kept above the floor (or the domain's lower
            z bound) [m].
        ceiling_margin_m: clearance kept below the domain's upper z bound [m].
        edge_margin_m: clearance kept inside the domain's x/y bounds [m]: the
            model has no wind, the plant drifts with it (fig314, 2 m/s: 12.8 m
            past the edge without a margin).
        lag_s: autopilot lag of the climb rate [s] (plant ``tau_vz``).
        turn_lag_s: autopilot lag of the turn rate [s] (plant ``tau_omega``).
        accel_factor: share of the climb and turn accelerations the plan
            counts on in the envelope's stopping distance and turn-around.
            Commanded the next step's rate as is, the plant's first-order
            lags realize ~0.49 (turn) / ~0.63 (climb) of each step's change
            (fig314: the heading rate grew ~0.15 deg/s per second against 0.3
            planned); through :func:`lead_compensated_setpoint` ~0.99. Kept
            at 0.5 as a margin (the model has no wind); fig314's path is the
            same with 1.0 (it turns at the limit from the start).
        turn_lookahead: ``T`` [s]; ``None``: :func:`turn_lookahead_s`.
        turn_rows: ``"recoverable"`` or ``"linear"`` (see above).
        drift_m_s: drift speed toward an edge the recoverable turn allows
            for [m/s] (the model has no wind; the shipped scenarios blow 2 m/s).
        recovery_accel_factor: share of the turn acceleration the recoverable
            turn counts on (the lead realizes ~0.99; the wind is in
            ``drift_m_s``). ``accel_factor`` 0.5 on top of the drift made the
            turn-away ~620 m, more than half of fig314's 1000 m domain, and
            the rows of two sides fought in a corner (the wing left the domain).
        weight: cost per metre of a violated row (per step).
        climb_weight: cost per m/s of climb/descent rate (per step).
    """

    floor_m: float = 0.0
    floor_margin_m: float = 5.0
    ceiling_margin_m: float = 2.0
    edge_margin_m: float = 25.0
    lag_s: float = 1.0
    turn_lag_s: float = 1.5
    accel_factor: float = 0.5
    turn_lookahead: float | None = None
    turn_rows: Literal["recoverable", "linear"] = "recoverable"
    drift_m_s: float = 2.0
    recovery_accel_factor: float = 1.0
    weight: float = 500.0
    climb_weight: float = 0.1

    def __post_init__(self) -> None:
        for name in ("floor_margin_m", "ceiling_margin_m", "edge_margin_m", "lag_s",
                     "turn_lag_s", "weight", "climb_weight", "drift_m_s"):
            v = float(getattr(self, name))
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"FixedWingSafety.{name} must be finite and >= 0, got {v}")
        if not math.isfinite(self.floor_m):
            raise ValueError(f"FixedWingSafety.floor_m must be finite, got {self.floor_m}")
        if not 0.0 < self.recovery_accel_factor <= 1.0:
            raise ValueError(f"FixedWingSafety.recovery_accel_factor must be in (0, 1], got "
                             f"{self.recovery_accel_factor}")
        if not 0.0 < self.accel_factor <= 1.0:
            raise ValueError(f"FixedWingSafety.accel_factor must be in (0, 1], got "
                             f"{self.accel_factor}")
        if self.turn_rows not in ("recoverable", "linear"):
            raise ValueError(f"FixedWingSafety.turn_rows must be 'recoverable' or 'linear', "
                             f"got {self.turn_rows!r}")
        if self.turn_lookahead is not None and not (
                math.isfinite(self.turn_lookahead) and self.turn_lookahead >= 0):
            raise ValueError("FixedWingSafety.turn_lookahead must be >= 0 or None")

    def climb_stop_s(self, spec: FixedWingSpec) -> float:
        """``c_z`` [s]: stopping distance per m/s of descent (chord bound + lag)."""
        return spec.vz_max_m_s / (2.0 * self.accel_factor * spec.uz_max_m_s2) + self.lag_s

    def lookahead_s(self, spec: FixedWingSpec) -> float:
        """``T`` [s] of the domain rows."""
        if self.turn_lookahead is not None:
            return float(self.turn_lookahead)
        return turn_lookahead_s(spec, lag_s=self.turn_lag_s, accel_factor=self.accel_factor)

    def bounds(self, pos_lb: ArrayLike | None, pos_ub: ArrayLike | None
               ) -> tuple[FloatArray, FloatArray]:
        """Envelope box ``(lo, hi)`` [m]: the domain shrunk by the margins (x/y
        only where both sides are given), floor ``floor_m`` without a domain."""
        lo = np.full(3, -np.inf)
        hi = np.full(3, np.inf)
        if pos_lb is not None:
            lo = np.broadcast_to(np.asarray(pos_lb, float), (3,)).copy()
        if pos_ub is not None:
            hi = np.broadcast_to(np.asarray(pos_ub, float), (3,)).copy()
        lo[2] = (lo[2] if np.isfinite(lo[2]) else self.floor_m) + self.floor_margin_m
        for a in (0, 1):
            if np.isfinite(lo[a]) and np.isfinite(hi[a]):
                m = min(self.edge_margin_m, 0.25 * (hi[a] - lo[a]))
                lo[a], hi[a] = lo[a] + m, hi[a] - m
        if np.isfinite(hi[2]):
            hi[2] = max(hi[2] - self.ceiling_margin_m, lo[2])
        return lo, hi


def _side_violation(spec: FixedWingSpec, safety: FixedWingSafety, pos: FloatArray,
                    phi: FloatArray, omega: FloatArray, lo: FloatArray, hi: FloatArray,
                    sense: float | None) -> FloatArray:
    """``sgn (p - bound) + E`` per x/y side with a finite bound, ``(n_sides, K)``."""
    out = []
    for axis in (0, 1):
        for side, bound, sgn in (("lb", lo[axis], -1.0), ("ub", hi[axis], 1.0)):
            if np.isfinite(bound):
                e = excursion_value(spec, safety, phi - _EDGE_NORMALS[(axis, side)], omega,
                                    sense)
                out.append(sgn * (pos[:, axis] - bound) + e)
    return np.array(out).reshape(-1, pos.shape[0])


def recovery_sense(spec: FixedWingSpec, safety: FixedWingSafety, x0: ArrayLike,
                   phi_bar: FloatArray, om_bar: FloatArray, dt_s: float,
                   lo: FloatArray, hi: FloatArray) -> float:
    """Turn sense (+1 counter-clockwise, -1) of the recovery manoeuvre the
    domain rows of one plan assume: one manoeuvre for all four sides (each
    side alone would pick its own sense, and in a corner the rows of two sides
    then asked for opposite turns and their sum for none). The sense whose
    summed violation along the constant-rate extrapolation ``(phi_bar,
    om_bar)`` from ``x0`` is smaller; on a tie the one with more room."""
    x = np.asarray(x0, float)
    heads = np.r_[x[3], phi_bar[:-1]]
    pos = x[None, :2] + np.cumsum(spec.speed_m_s * dt_s
                                  * np.stack([np.cos(heads), np.sin(heads)], axis=1), axis=0)
    best, best_key = 1.0, (math.inf, math.inf)
    for sense in (1.0, -1.0) if x[5] >= 0 else (-1.0, 1.0):
        v = _side_violation(spec, safety, pos, phi_bar, om_bar, lo, hi, sense)
        if v.size == 0:
            return best
        key = (round(float(np.maximum(v, 0.0).sum()), 6), float(v.max()))
        if key < best_key:
            best, best_key = sense, key
    return best


def add_safety_envelope(milp: Milp, vv: VehicleVars, *, spec: FixedWingSpec,
                        safety: FixedWingSafety, dt_s: float,
                        pos_lb: ArrayLike | None = None,
                        pos_ub: ArrayLike | None = None) -> IntArray:
    """Add the rows and costs of :class:`FixedWingSafety` for one fixed-wing.

    Returns:
        The slack columns (>= 0, cost ``weight``); all 0 for a safe plan.
    """
    state = vv.extra["state"]
    n_steps = state.shape[0] - 1
    lo, hi = safety.bounds(pos_lb, pos_ub)
    cz = safety.climb_stop_s(spec)
    tt = safety.lookahead_s(spec) / dt_s
    slacks: list[IntArray] = []

    def soft(cols: IntArray, coefs: FloatArray, bound: float, side: str) -> None:
        # one row per step k = 1..N (cols (N, w)), each with its own slack
        s = milp.add_vars(n_steps, lb=0.0, cost=safety.weight)
        slacks.append(s)
        full = np.concatenate([cols, s[:, None]], axis=1)
        if side == "lb":
            milp.add_rows(full, np.r_[coefs, 1.0], lb=bound)
        else:
            milp.add_rows(full, np.r_[coefs, -1.0], ub=bound)

    z, vz = state[1:, 2], state[1:, 4]
    for bound, side in ((lo[2], "lb"), (hi[2], "ub")):
        if np.isfinite(bound):
            # z + cz min(vz, 0) >= F  <=>  z >= F and z + cz vz >= F (above alike)
            soft(z[:, None], np.array([1.0]), float(bound), side)
            soft(np.stack([z, vz], axis=1), np.array([1.0, cz]), float(bound), side)
    x0 = milp.bounds(state[0])[0]
    phi_bar = float(x0[3]) + float(x0[5]) * dt_s * np.arange(1, n_steps + 1)
    om_bar = np.full(n_steps, float(x0[5]))
    # the plan's reach about that extrapolation within the horizon
    t_k = dt_s * np.arange(1, n_steps + 1)
    half_om = np.maximum(spec.uomega_max_rad_s2 * t_k, 0.05 * spec.omega_max_rad_s)
    half_psi = np.maximum(0.5 * spec.uomega_max_rad_s2 * t_k**2, math.radians(5.0))
    sense = recovery_sense(spec, safety, x0, phi_bar, om_bar, dt_s, lo, hi)
    for axis in (0, 1):
        p, prev = state[1:, axis], state[:-1, axis]
        for bound, side in ((lo[axis], "lb"), (hi[axis], "ub")):
            if not np.isfinite(bound):
                continue
            soft(p[:, None], np.array([1.0]), float(bound), side)
            if safety.turn_rows == "linear":
                soft(np.stack([p, prev], axis=1), np.array([1.0 + tt, -tt]), float(bound),
                     side)
                continue
            # sgn p_k + E(phi_k - n, omega_k) <= sgn bound, E linearized at the
            # constant-rate extrapolation (phi_bar, om_bar)
            sgn = 1.0 if side == "ub" else -1.0
            e0, g_psi, g_om = excursion_plane(
                spec, safety, phi_bar - _EDGE_NORMALS[(axis, side)], om_bar, half_psi,
                half_om, sense)
            s_col = milp.add_vars(n_steps, lb=0.0, cost=safety.weight)
            slacks.append(s_col)
            milp.add_rows(np.stack([p, state[1:, 3], state[1:, 5], s_col], axis=1),
                          np.stack([np.full(n_steps, sgn), g_psi, g_om,
                                    -np.ones(n_steps)], axis=1),
                          ub=sgn * float(bound) - e0 + g_psi * phi_bar + g_om * om_bar)
    if safety.climb_weight > 0:
        milp.add_l1(vz, weight=safety.climb_weight)
    return np.concatenate(slacks) if slacks else np.empty(0, np.int64)


# ------------------------------------------------------- encounters beyond N
def _current_motion(problem: SubsystemProblem, v: int) -> tuple[FloatArray, FloatArray] | None:
    """Current position and Cartesian velocity of vehicle ``v`` (from its fixed
    step-0 columns), or ``None`` for a model without either."""
    vv = problem.vehicles[v]
    milp = problem.milp
    model = problem.models[v]
    if "state" in vv.extra and isinstance(model, FixedWing):
        x0 = milp.bounds(vv.extra["state"][0])[0]
        s = model.spec.speed_m_s
        return x0[:3].copy(), np.array([s * math.cos(x0[3]), s * math.sin(x0[3]), x0[4]])
    if vv.vel is not None and vv.dim == 3:
        return milp.bounds(vv.pos[0])[0].copy(), milp.bounds(vv.vel[0])[0].copy()
    return None


def add_encounter_separation(problem: SubsystemProblem, *, d_col_m: float,
                             margin_m: float = 0.0, extra_m: float = 10.0,
                             lookahead_s: float = 60.0, weight: float = 100.0,
                             ) -> list[tuple[int, int, FloatArray, float, int]]:
    """Start evading an encounter that lies beyond the horizon (fixed-wing pairs).

    The hard avoidance (2.44-2.45) only sees conflicts within ``N dt``; two
    fixed-wings closing head-on at 36 m/s enter a 10 s horizon 360 m apart,
    when each can still move ~16 m sideways and ~8 m up or down in the time
    left -- just enough for d_col = 30 m with a perfect plant, not with the
    autopilot's lags. For every pair with a fixed-wing whose straight-line
    extrapolation from the current states reaches its closest point of
    approach (CPA) within ``lookahead_s`` and passes closer than
    ``D = d_col + margin + extra``, the miss vector ``m`` (relative position at
    the CPA, perpendicular to the relative velocity) fixes a direction and the
    terminal relative position must satisfy ``(p_j,N - p_i,N) . m_hat >= D``
    (soft, ``weight`` per metre). The direction is the one the pair already
    drifts apart in (no crossing over), it does not depend on which vehicle
    builds the problem (both flip ``r`` and ``m``), and along-track motion does
    not change the product. An exact collision course (``|m|`` < 1 mm) is
    broken horizontally, to the right of the lexicographically first
    vehicle's relative velocity -- the same for both vehicles.

    Returns:
        ``(i, j, m_hat, D, slack column)`` per constrained pair.
    """
    out: list[tuple[int, int, FloatArray, float, int]] = []
    n = problem.horizon
    need = float(d_col_m) + float(margin_m) + float(extra_m)
    motion = [_current_motion(problem, v) for v in range(problem.num_vehicles)]
    for i, j in problem.pairs():
        if not (isinstance(problem.models[i], FixedWing)
                or isinstance(problem.models[j], FixedWing)):
            continue
        mi, mj = motion[i], motion[j]
        if mi is None or mj is None:
            continue
        r = mj[0] - mi[0]
        w = mj[1] - mi[1]
        ww = float(w @ w)
        if ww < 1e-6:
            continue
        t_cpa = -float(r @ w) / ww
        if not 0.0 < t_cpa <= lookahead_s:
            continue
        miss = r + t_cpa * w
        dist = float(np.linalg.norm(miss))
        if dist >= need:
            continue
        if dist > 1e-3:
            m_hat = miss / dist
        else:
            first_is_i = tuple(mi[0]) <= tuple(mj[0])
            wf = w if first_is_i else -w
            right = np.array([wf[1], -wf[0], 0.0])
            nr = float(np.linalg.norm(right))
            if nr < 1e-9:
                continue
            m_hat = (right if first_is_i else -right) / nr
        s = int(problem.milp.add_vars(1, lb=0.0)[0])
        problem.add_objective("encounter", np.array([s]), float(weight))
        pi_n, pj_n = problem.vehicles[i].pos[n], problem.vehicles[j].pos[n]
        problem.milp.add_row(np.r_[pj_n, pi_n, s], np.r_[m_hat, -m_hat, 1.0], lb=need)
        out.append((i, j, m_hat, need, s))
    return out


# ----------------------------------------------------------- safe manoeuvre
def _envelope_violation(states: FloatArray, spec: FixedWingSpec, safety: FixedWingSafety,
                        dt_s: float, pos_lb: ArrayLike | None, pos_ub: ArrayLike | None
                        ) -> tuple[float, float]:
    """Largest violation [m] of the envelope rows along simulated ``states``
    (N+1, 6): ``(vertical, horizontal)``."""
    lo, hi = safety.bounds(pos_lb, pos_ub)
    cz = safety.climb_stop_s(spec)
    tt = safety.lookahead_s(spec) / dt_s
    z, vz = states[1:, 2], states[1:, 4]
    vert = np.concatenate([lo[2] - z, lo[2] - (z + cz * vz), z - hi[2], z + cz * vz - hi[2]])
    horiz = [np.zeros(1)]
    for axis in (0, 1):
        p, prev = states[1:, axis], states[:-1, axis]
        horiz += [lo[axis] - p, p - hi[axis]]
        if safety.turn_rows == "linear":
            ahead = p + tt * (p - prev)
            horiz += [lo[axis] - ahead, ahead - hi[axis]]
    if safety.turn_rows == "recoverable":
        # one recovery sense for all sides, the better of the two, per step
        v = [_side_violation(spec, safety, states[1:, :2], states[1:, 3], states[1:, 5], lo,
                             hi, sense) for sense in (1.0, -1.0)]
        if v[0].size:
            horiz.append(np.minimum(v[0].max(axis=0), v[1].max(axis=0)))
    vert = vert[np.isfinite(vert)]
    hz = np.concatenate(horiz)
    hz = hz[np.isfinite(hz)]
    return (max(0.0, float(vert.max())) if vert.size else 0.0,
            max(0.0, float(hz.max())) if hz.size else 0.0)


def joint_maneuver(own: VehicleView, team: Sequence[VehicleView], *, dt_s: float,
                   horizon: int, d_col_m: float | None = None, margin_m: float = 0.0,
                   domain: tuple[ArrayLike | None, ArrayLike | None] = (None, None),
                   max_combinations: int = 729,
                   ) -> tuple[FloatArray, FloatArray, FloatArray, float] | None:
    """Best-effort safe command of a fixed-wing, consistent between the vehicles
    that need one (the body of :func:`agents.control.mpc.maneuver_fallback`).

    The own vehicle and the teammates that could come within ``d_col +
    margin`` of it within the horizon (current distance at most that plus
    both vehicles' top speeds times ``N dt``; all teammates when ``d_col_m``
    is ``None``) are put in a canonical order (by ``vehicle_id``); every
    fixed-wing gets the manoeuvres of :func:`maneuvers` (hold, climb/descend,
    turn, combined), every double integrator its braking path. Joint
    combinations are ranked by, in this order: the fixed-wings' largest
    vertical envelope violation (:class:`FixedWingSafety`: ground and ceiling
    with the stopping distance), the separation deficit below ``d_col +
    margin``, the largest horizontal envelope violation (domain with the
    turn-around look-ahead), and then the smallest predicted separation
    (instants and segment midpoints), capped at twice ``d_col + margin``
    (beyond that, separation buys nothing and the first option -- hold --
    wins); first in canonical order on ties.

    Returns:
        ``(rates after one step (vz, omega), first input, own positions (N+1, 3),
        predicted smallest separation [m] (inf alone))``, or ``None`` when the
        own vehicle is no fixed-wing or a teammate's kind is not supported.
    """
    from agents.control.dynamics import DoubleIntegrator
    from agents.control.mpc import safe_command

    if not isinstance(own.model, FixedWing):
        return None
    pos_lb, pos_ub = domain

    def top_speed(model: object) -> float | None:
        if isinstance(model, FixedWing):
            return float(math.hypot(model.spec.speed_m_s, model.spec.vz_max_m_s))
        if isinstance(model, DoubleIntegrator) and model.dim == 3:
            return float(np.linalg.norm(np.asarray(model.spec.v_max, float)))
        return None

    p_own = np.asarray(own.state, float)[:3]
    v_own = top_speed(own.model)
    assert v_own is not None
    members = {own.vehicle_id: own}
    for tm in team:
        if tm.vehicle_id == own.vehicle_id:
            continue
        v_tm = top_speed(tm.model)
        if v_tm is None:
            return None
        gap = float(np.linalg.norm(np.asarray(tm.state, float)[:3] - p_own))
        if d_col_m is None or gap <= d_col_m + margin_m + (v_own + v_tm) * horizon * dt_s:
            members[tm.vehicle_id] = tm
    order = sorted(members.values(), key=lambda v: v.vehicle_id)
    opts: list[list[tuple[FloatArray, FloatArray, FloatArray, float, float]]] = []
    for veh in order:
        model = veh.model
        x0 = np.asarray(veh.state, dtype=float)
        if isinstance(model, FixedWing):
            safety = model.safety or FixedWingSafety()
            row = []
            for u, st in maneuvers(model.spec, x0, horizon=horizon, dt_s=dt_s,
                                   discretization=model.discretization,
                                   heading=model.heading):
                vert, horiz = _envelope_violation(st, model.spec, safety, dt_s, pos_lb, pos_ub)
                row.append((st[:, :3], u, st[1, 4:6], vert, horiz))
            opts.append(row)
        else:
            v1, u0, plan = safe_command(cast("VehicleModel", model), x0, dt_s=dt_s,
                                        horizon=horizon)
            opts.append([(plan, np.repeat(u0[None], horizon, axis=0), v1, 0.0, 0.0)])
    me = [v.vehicle_id for v in order].index(own.vehicle_id)
    need = math.inf if d_col_m is None else float(d_col_m) + float(margin_m)
    cap = 2.0 * need

    def dense(p: FloatArray) -> FloatArray:
        return np.concatenate([p, 0.5 * (p[:-1] + p[1:])], axis=0)

    paths = [[dense(o[0]) for o in vo] for vo in opts]
    best: tuple[int, ...] | None = None
    best_key: tuple[float, float, float, float] | None = None
    best_sep = math.inf
    combos = itertools.islice(itertools.product(*[range(len(o)) for o in opts]),
                              max_combinations)
    for combo in combos:
        sep = math.inf
        for i, j in itertools.combinations(range(len(order)), 2):
            d = np.linalg.norm(paths[i][combo[i]][1:] - paths[j][combo[j]][1:], axis=1)
            sep = min(sep, float(d.min()))
        vert = max(opts[v][c][3] for v, c in enumerate(combo))
        horiz = max(opts[v][c][4] for v, c in enumerate(combo))
        deficit = max(0.0, need - sep) if math.isfinite(need) else 0.0
        key = (round(vert, 3), round(deficit, 3), round(horiz, 3), -min(sep, cap))
        if best_key is None or key < best_key:
            best, best_key, best_sep = combo, key, sep
    if best is None:
        return None
    pos, u, rates, _, _ = opts[me][best[me]]
    return np.asarray(rates, float).copy(), np.asarray(u[0], float).copy(), pos.copy(), best_sep


def maneuver_penalty(model: object, states: FloatArray, dt_s: float,
                     domain: tuple[ArrayLike | None, ArrayLike | None] = (None, None)) -> float:
    """Envelope cost [objective units] of a simulated manoeuvre (N+1, 6):
    ``weight`` times the summed vertical and horizontal violations of
    :class:`FixedWingSafety`; 0 for other models or without an envelope. For
    ranking MIP starts, whose LP completion cannot undo a partition sequence
    that flies out of the domain."""
    if not isinstance(model, FixedWing) or model.safety is None:
        return 0.0
    vert, horiz = _envelope_violation(states, model.spec, model.safety, dt_s, *domain)
    return model.safety.weight * (vert + horiz)


# ------------------------------------------------- lead on the rate commands
def lag_response(current: float, command: float, *, dt_s: float, tau_s: float,
                 rate_max: float) -> float:
    """Value after ``dt_s`` of a rate-limited first-order lag held at ``command``.

    ``y' = clip((command - y) / tau, -rate_max, rate_max)``, ``y(0) = current``:
    the autopilot model of a fixed-wing's climb and turn rates (the simulated
    plant's, ``agents.sim.plants.FixedWingPlant``, up to its 0.05 s substeps).
    ``tau_s = 0``: the rate limit alone.
    """
    d = float(command) - float(current)
    sgn = 1.0 if d >= 0.0 else -1.0
    a = abs(d)
    if tau_s <= 0.0:
        return float(current) + sgn * min(a, rate_max * dt_s)
    if a <= rate_max * tau_s:  # never rate-limited: plain exponential
        return float(current) + d * (1.0 - math.exp(-dt_s / tau_s))
    t_sat = (a - rate_max * tau_s) / rate_max  # end of the rate-limited phase
    if t_sat >= dt_s:
        return float(current) + sgn * rate_max * dt_s
    return float(command) - sgn * rate_max * tau_s * math.exp(-(dt_s - t_sat) / tau_s)


def lead_command(current: float, target: float, *, dt_s: float, tau_s: float,
                 rate_max: float, value_max: float) -> float:
    """Command that brings a rate-limited first-order lag to ``target`` in ``dt_s``.

    The inverse of :func:`lag_response` (a one-step deadbeat lead): the MPC
    plans the rate ``target`` one step ahead; commanding it as is, a lag
    ``tau`` realizes only ``1 - exp(-dt / tau)`` of the change (0.49 for the
    turn rate, tau 1.5 s, dt 1 s). ``target`` is clipped to ``+-value_max``
    first; a change beyond ``rate_max * dt_s`` (not reachable in one step)
    gets the smallest command that keeps the lag rate-limited for the whole
    step. The command is clipped to ``+-value_max`` (the autopilot's limit),
    so a target at the limit is approached, not reached, within the step.
    """
    if not (math.isfinite(dt_s) and dt_s > 0):
        raise ValueError(f"dt_s must be > 0, got {dt_s}")
    if not (math.isfinite(tau_s) and tau_s >= 0 and math.isfinite(rate_max) and rate_max > 0
            and value_max > 0):
        raise ValueError("tau_s must be >= 0, rate_max and value_max > 0")
    tgt = min(max(float(target), -value_max), value_max)
    d = tgt - float(current)
    if tau_s == 0.0 or d == 0.0:
        return tgt
    sgn = 1.0 if d > 0.0 else -1.0
    a = abs(d)
    r, tau = rate_max, tau_s
    gain = 1.0 - math.exp(-dt_s / tau)
    if a <= r * tau * gain:  # the exponential alone gets there
        step = a / gain
    elif a >= r * dt_s:  # beyond the rate limit: saturate the whole step
        step = r * (dt_s + tau)
    else:
        # rate-limited until (c - y) = r tau, then exponential; the change after
        # dt, f(D) = D - r tau exp((D - r (dt + tau)) / (r tau)), is increasing in
        # the command offset D on [r tau, r (dt + tau)] from r tau gain to r dt.
        top = r * (dt_s + tau)
        lo, hi = r * tau, top
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            if mid - r * tau * math.exp((mid - top) / (r * tau)) < a:
                lo = mid
            else:
                hi = mid
        step = 0.5 * (lo + hi)
    return min(max(float(current) + sgn * step, -value_max), value_max)


def lead_compensated_setpoint(spec: FixedWingSpec, rates_now: ArrayLike,
                              rates_next: ArrayLike, dt_s: float, *,
                              safety: FixedWingSafety | None = None) -> FloatArray:
    """Climb- and turn-rate commands ``(vz, omega)`` for a lagged autopilot.

    The MPC's command is the rate pair after one step (``MpcCommand.velocity``);
    the autopilot follows a rate command through first-order lags (the
    envelope's ``lag_s`` for v_z, ``turn_lag_s`` for omega) and its
    acceleration limits (``uz_max``, ``uomega_max``). This returns, per axis,
    :func:`lead_command`: the command whose lagged response reaches the
    planned rate at the end of the step from the measured rate ``rates_now``,
    so the plant realizes the planned acceleration instead of about half of it
    (see ``FixedWingSafety.accel_factor``). Non-finite measured rates: the plan's
    rates, clipped to the limits.

    Args:
        spec: the fixed-wing's limits.
        rates_now: measured ``(vz, omega)`` [m/s, rad/s] at the start of the step.
        rates_next: planned ``(vz, omega)`` after the step.
        dt_s: how long the command is held [s] (the control step).
        safety: where the lags come from (default ``FixedWingSafety()``).

    Returns:
        ``(vz_cmd, omega_cmd)``, within ``+-vz_max``, ``+-omega_max``.
    """
    sf = safety or FixedWingSafety()
    now = np.asarray(rates_now, dtype=float).reshape(2)
    nxt = np.asarray(rates_next, dtype=float).reshape(2)
    vmax = np.array([spec.vz_max_m_s, spec.omega_max_rad_s])
    if not np.all(np.isfinite(nxt)):
        raise ValueError("rates_next must be finite")
    if not np.all(np.isfinite(now)):
        return np.asarray(np.clip(nxt, -vmax, vmax))
    taus = (sf.lag_s, sf.turn_lag_s)
    rmax = (spec.uz_max_m_s2, spec.uomega_max_rad_s2)
    return np.array([lead_command(float(now[i]), float(nxt[i]), dt_s=dt_s, tau_s=taus[i],
                                  rate_max=rmax[i], value_max=float(vmax[i]))
                     for i in range(2)])
