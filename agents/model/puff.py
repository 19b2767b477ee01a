"""Gaussian puff solution of the advection-diffusion equation, thesis eq. (3.5).

An instantaneous point release of mass ``Q`` [kg] at ``(x0, y0, z0)`` [m] and time
``t0`` [s], lateral eddy diffusivity ``K_x = K_y`` [m^2/s], vertical diffusivity
``K_z`` [m^2/s] (given, not estimated), constant horizontal wind, and total
reflection at the ground ``z = 0`` (boundary condition 3.3c). The concentration is
in kg/m^3 and is exactly zero before the release (``t <= t0``).

The thesis restricts the wind to the x axis (``v_w = (v_wx, 0, 0)``). With
``K_x = K_y`` the same closed form holds for any constant horizontal wind
``(v_wx, v_wy)``, so a ``y`` component is accepted; a vertical component is not.

Two evaluators share one formula:

* :func:`concentration` / :func:`sensitivities` -- vectorized numpy, analytic
  gradient w.r.t. ``theta`` (used by the estimator and by experiments);
* :func:`concentration_casadi` -- the same expression on CasADi symbols, so that
  the design NLP gets exact derivatives by automatic differentiation.

All coordinates are in the local ENU frame [m]; time in seconds.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

THETA_NAMES: tuple[str, ...] = ("Q", "Kx", "x0", "y0", "z0", "t0")
"""Order of the unknown parameters theta = (Q, K_x, x0, y0, z0, t0)."""

THETA_UNITS: tuple[str, ...] = ("kg", "m^2/s", "m", "m", "m", "s")
N_THETA = len(THETA_NAMES)

_NORM = 8.0 * np.pi**1.5


@dataclass(frozen=True)
class PuffConstants:
    """Known (not estimated) quantities of the puff model.

    Attributes:
        kz_m2_s: vertical eddy diffusivity K_z [m^2/s] (Table 3.1: 0.2113).
        wind_m_s: constant wind (v_wx, v_wy, v_wz) [m/s]; v_wz must be 0.
    """

    kz_m2_s: float = 0.2113
    wind_m_s: tuple[float, float, float] = (0.5, 0.0, 0.0)

    def __post_init__(self) -> None:
        if not self.kz_m2_s > 0.0:
            raise ValueError(f"kz_m2_s must be > 0, got {self.kz_m2_s}")
        if len(self.wind_m_s) != 3:
            raise ValueError("wind_m_s must have three components (east, north, up)")
        if self.wind_m_s[2] != 0.0:
            raise ValueError("wind_m_s[2] (vertical wind) must be 0 for the puff model (3.5)")


def theta_from_mapping(values: dict[str, float]) -> NDArray[np.float64]:
    """Return theta as an array from a mapping with the six names of THETA_NAMES.

    Raises:
        ValueError: naming the first missing or unknown key.
    """
    unknown = sorted(set(values) - set(THETA_NAMES))
    if unknown:
        raise ValueError(f"unknown parameter name(s) {unknown}; expected {list(THETA_NAMES)}")
    missing = [n for n in THETA_NAMES if n not in values]
    if missing:
        raise ValueError(f"missing parameter(s) {missing}; expected {list(THETA_NAMES)}")
    theta = np.array([float(values[n]) for n in THETA_NAMES])
    bad = [n for n, v in zip(THETA_NAMES, theta) if not np.isfinite(v)]
    if bad:
        raise ValueError(f"parameter(s) {bad} must be finite numbers")
    return theta


def theta_to_mapping(theta: ArrayLike) -> dict[str, float]:
    """Inverse of :func:`theta_from_mapping`."""
    arr = np.asarray(theta, dtype=float).reshape(N_THETA)
    return {n: float(v) for n, v in zip(THETA_NAMES, arr)}


def _split_points(points: ArrayLike) -> tuple[NDArray[np.float64], ...]:
    p = np.asarray(points, dtype=float)
    if p.ndim == 1:
        p = p[None, :]
    if p.shape[-1] != 4:
        raise ValueError(f"points must have 4 columns (x, y, z, t), got shape {p.shape}")
    return p[..., 0], p[..., 1], p[..., 2], p[..., 3]


def _terms(theta: ArrayLike, points: ArrayLike, consts: PuffConstants) -> dict[str, Any]:
    q, kx, x0, y0, z0, t0 = np.asarray(theta, dtype=float).reshape(N_THETA)
    x, y, z, t = _split_points(points)
    kz = consts.kz_m2_s
    vx, vy, _ = consts.wind_m_s
    dt_raw = t - t0
    released = dt_raw > 0.0
    dt = np.where(released, dt_raw, 1.0)  # placeholder keeps the formula finite
    a = (x - x0) - vx * dt
    b = (y - y0) - vy * dt
    horiz = np.exp(-(a * a + b * b) / (4.0 * kx * dt))
    zm, zp = z - z0, z + z0
    g1 = np.exp(-(zm * zm) / (4.0 * kz * dt))
    g2 = np.exp(-(zp * zp) / (4.0 * kz * dt))
    base = np.where(released, q / (_NORM * kx * np.sqrt(kz) * dt**1.5) * horiz, 0.0)
    return dict(q=q, kx=kx, kz=kz, vx=vx, vy=vy, dt=dt, a=a, b=b, zm=zm, zp=zp, g1=g1,
                g2=g2, base=base)


def concentration(
    theta: ArrayLike, points: ArrayLike, consts: PuffConstants
) -> NDArray[np.float64]:
    """Concentration C(theta, p) [kg/m^3] at points p = (x, y, z, t), eq. (3.5).

    Args:
        theta: (Q, K_x, x0, y0, z0, t0) in (kg, m^2/s, m, m, m, s).
        points: array (..., 4) of (x, y, z, t) in m and s.
        consts: known K_z and wind.

    Returns:
        Array of shape ``points.shape[:-1]`` (1-D input gives shape (1,)).
    """
    s = _terms(theta, points, consts)
    return np.asarray(s["base"] * (s["g1"] + s["g2"]))


def sensitivities(
    theta: ArrayLike, points: ArrayLike, consts: PuffConstants
) -> NDArray[np.float64]:
    """Analytic gradient dC/dtheta at each point, eq. (3.26).

    Returns:
        Array of shape ``points.shape[:-1] + (6,)``, columns in THETA_NAMES order,
        each in units of (kg/m^3) per unit of the parameter. Zero before release.
    """
    s = _terms(theta, points, consts)
    base, g1, g2, dt, kx, kz = s["base"], s["g1"], s["g2"], s["dt"], s["kx"], s["kz"]
    a, b, zm, zp = s["a"], s["b"], s["zm"], s["zp"]
    gsum = g1 + g2
    c = base * gsum
    r2 = a * a + b * b
    d_q = c / s["q"]
    d_kx = c * (-1.0 / kx + r2 / (4.0 * kx * kx * dt))
    d_x0 = c * a / (2.0 * kx * dt)
    d_y0 = c * b / (2.0 * kx * dt)
    d_z0 = base * (g1 * zm - g2 * zp) / (2.0 * kz * dt)
    # dC/d(dt); dt = t - t0 so dC/dt0 = -dC/d(dt).
    advect = (a * s["vx"] + b * s["vy"]) / (2.0 * kx * dt)
    d_dt = c * (-1.5 / dt + advect + r2 / (4.0 * kx * dt * dt))
    d_dt = d_dt + base * (g1 * zm * zm + g2 * zp * zp) / (4.0 * kz * dt * dt)
    return np.stack([d_q, d_kx, d_x0, d_y0, d_z0, -d_dt], axis=-1)


def sensitivity_z0_squared(
    theta: ArrayLike, points: ArrayLike, consts: PuffConstants
) -> NDArray[np.float64]:
    """dC/dw at each point for ``w = z0^2`` (C is even in z0, a function of w).

    With ``s = 4 K_z dt``, the vertical factor is
    ``exp(-(z^2 + w) / s) * 2 cosh(2 z sqrt(w) / s)``, whose w-derivative
    ``exp(-(z^2 + w) / s) (2 / s) (-cosh(u) + (2 z^2 / s) sinh(u) / u)``,
    ``u = 2 z sqrt(w) / s``, is finite and generally nonzero at ``w = 0``,
    where ``dC/dz0`` vanishes. Equals ``dC/dz0 / (2 z0)`` for ``z0 > 0``.

    Returns:
        Array of shape ``points.shape[:-1]`` [(kg/m^3) / m^2]; zero before release.
    """
    s = _terms(theta, points, consts)
    z0 = float(np.asarray(theta, dtype=float).reshape(N_THETA)[4])
    g1, g2 = s["g1"], s["g2"]
    z = s["zm"] + z0
    sz = 4.0 * s["kz"] * s["dt"]
    u = 2.0 * z * z0 / sz
    # exp(-(z^2 + w) / s) cosh(u) = (g1 + g2) / 2 and exp(-(z^2 + w) / s) sinh(u) / u
    # = (g1 - g2) / (2 u), which cancels for small u: there its series instead
    small = np.abs(u) < 1e-4
    safe_u = np.where(small, 1.0, u)
    s_term = np.where(small, np.exp(-(z * z + z0 * z0) / sz) * (1.0 + u * u / 6.0),
                      0.5 * (g1 - g2) / safe_u)
    vert = (2.0 / sz) * (-0.5 * (g1 + g2) + (2.0 * z * z / sz) * s_term)
    return np.asarray(s["base"] * vert)


def concentration_casadi(theta: Any, point: Any, consts: PuffConstants) -> Any:
    """Eq. (3.5) on CasADi symbols (SX or MX), differentiable in theta and point.

    Args:
        theta: 6-vector (Q, K_x, x0, y0, z0, t0).
        point: 4-vector (x, y, z, t).
        consts: known K_z and wind.

    Returns:
        Scalar expression; zero (with zero gradient) before the release.
    """
    q, kx, x0, y0, z0, t0 = (theta[i] for i in range(N_THETA))
    x, y, z, t = (point[i] for i in range(4))
    kz = consts.kz_m2_s
    vx, vy, _ = consts.wind_m_s
    dt_raw = t - t0
    dt = ca.fmax(dt_raw, 1e-9)
    a = (x - x0) - vx * dt
    b = (y - y0) - vy * dt
    horiz = ca.exp(-(a * a + b * b) / (4.0 * kx * dt))
    vert = ca.exp(-((z - z0) ** 2) / (4.0 * kz * dt)) + ca.exp(-((z + z0) ** 2) / (4.0 * kz * dt))
    c = q / (_NORM * kx * np.sqrt(kz) * dt**1.5) * horiz * vert
    return ca.if_else(dt_raw > 0.0, c, 0.0)


def casadi_function(consts: PuffConstants) -> ca.Function:
    """CasADi Function ``C(theta[6], p[4]) -> (c, dc_dtheta[1x6])``."""
    th = ca.SX.sym("theta", N_THETA)
    p = ca.SX.sym("p", 4)
    c = concentration_casadi(th, p, consts)
    return ca.Function("puff", [th, p], [c, ca.jacobian(c, th)], ["theta", "p"], ["c", "dc_dtheta"])
