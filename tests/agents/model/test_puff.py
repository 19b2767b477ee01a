"""Gaussian puff (3.5): gradients, mass conservation, symmetry, drift, causality."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import integrate

from agents.model.puff import (
    N_THETA,
    THETA_NAMES,
    PuffConstants,
    casadi_function,
    concentration,
    sensitivities,
    sensitivity_z0_squared,
    theta_from_mapping,
    theta_to_mapping,
)

THETA = np.array([1000.0, 12.0, 2.0, 5.0, 3.0, 0.0])
CONSTS = PuffConstants(kz_m2_s=0.2113, wind_m_s=(0.5, 0.0, 0.0))


def _points_near_puff(rng: np.random.Generator, n: int, theta: np.ndarray,
                      consts: PuffConstants) -> np.ndarray:
    """Points inside the puff (within ~2 sigma) at times after the release."""
    t = theta[5] + rng.uniform(20.0, 200.0, n)
    dt = t - theta[5]
    sx = np.sqrt(2.0 * theta[1] * dt)
    sz = np.sqrt(2.0 * consts.kz_m2_s * dt)
    x = theta[2] + consts.wind_m_s[0] * dt + rng.uniform(-2, 2, n) * sx
    y = theta[3] + consts.wind_m_s[1] * dt + rng.uniform(-2, 2, n) * sx
    z = np.abs(theta[4] + rng.uniform(-2, 2, n) * sz)
    return np.column_stack([x, y, z, t])


def _fd_gradient(theta: np.ndarray, points: np.ndarray, consts: PuffConstants) -> np.ndarray:
    grads = np.zeros((points.shape[0], N_THETA))
    for j in range(N_THETA):
        h = 1e-5 * max(abs(theta[j]), 1.0)
        tp, tm = theta.copy(), theta.copy()
        tp[j] += h
        tm[j] -= h
        diff = concentration(tp, points, consts) - concentration(tm, points, consts)
        grads[:, j] = diff / (2 * h)
    return grads


def test_gradient_matches_central_differences() -> None:
    rng = np.random.default_rng(1)
    pts = _points_near_puff(rng, 50, THETA, CONSTS)
    ana = sensitivities(THETA, pts, CONSTS)
    fd = _fd_gradient(THETA, pts, CONSTS)
    scale = np.max(np.abs(ana), axis=0)  # per-parameter column scale
    assert np.all(scale > 0)
    np.testing.assert_allclose(ana / scale, fd / scale, atol=1e-6)


def test_gradient_matches_central_differences_with_cross_wind() -> None:
    consts = PuffConstants(kz_m2_s=0.3, wind_m_s=(1.0, -0.7, 0.0))
    theta = np.array([500.0, 8.0, -10.0, 20.0, 1.5, 5.0])
    pts = _points_near_puff(np.random.default_rng(2), 40, theta, consts)
    ana = sensitivities(theta, pts, consts)
    fd = _fd_gradient(theta, pts, consts)
    scale = np.max(np.abs(ana), axis=0)
    np.testing.assert_allclose(ana / scale, fd / scale, atol=1e-6)


@pytest.mark.parametrize("z0", [0.0, 1e-3, 0.4, 3.0, 30.0])
def test_sensitivity_in_z0_squared_matches_differences_and_the_chain_rule(z0: float) -> None:
    # dC/dw, w = z0^2: central differences in w (one-sided at w = 0), and
    # dC/dz0 / (2 z0) where z0 > 0; finite at the ground, where dC/dz0 = 0
    rng = np.random.default_rng(4)
    theta = THETA.copy()
    theta[4] = z0
    pts = _points_near_puff(rng, 40, theta, CONSTS)
    pts[:5, 2] = [0.0, 0.5, 5.0, 40.0, 80.0]  # heights with a large 2 z z0 / (4 Kz dt)
    pts[:5, 3] = theta[5] + 1.0
    ana = sensitivity_z0_squared(theta, pts, CONSTS)
    assert ana.shape == (40,) and np.all(np.isfinite(ana))
    w, h = z0 * z0, 1e-6 * max(z0 * z0, 1.0)

    def at(wv: float) -> np.ndarray:
        th = theta.copy()
        th[4] = np.sqrt(wv)
        return concentration(th, pts, CONSTS)

    fd = (at(w + h) - at(w)) / h if w < h else (at(w + h) - at(w - h)) / (2 * h)
    scale = max(float(np.max(np.abs(ana))), 1e-300)
    np.testing.assert_allclose(ana / scale, fd / scale, atol=1e-4)
    if z0 > 0.1:
        chain = sensitivities(theta, pts, CONSTS)[:, 4] / (2.0 * z0)
        np.testing.assert_allclose(ana / scale, chain / scale, atol=1e-9)


def test_numpy_matches_casadi_value_and_ad_gradient() -> None:
    f = casadi_function(CONSTS)
    pts = _points_near_puff(np.random.default_rng(3), 30, THETA, CONSTS)
    c_np = concentration(THETA, pts, CONSTS)
    g_np = sensitivities(THETA, pts, CONSTS)
    for i, p in enumerate(pts):
        c_ca, g_ca = f(THETA, p)
        assert float(c_ca) == pytest.approx(c_np[i], rel=1e-10)
        np.testing.assert_allclose(np.asarray(g_ca).ravel(), g_np[i], rtol=1e-8,
                                   atol=1e-12 * np.max(np.abs(g_np[i])))


def test_mass_is_conserved_over_half_space() -> None:
    """Integral of C over z >= 0 equals Q (ground reflection, 3.3c)."""
    consts = PuffConstants(kz_m2_s=0.2113, wind_m_s=(1.0, 0.0, 0.0))
    theta = np.array([1000.0, 12.0, 2.0, 5.0, 1.0, 0.0])
    t = 50.0
    dt = t - theta[5]
    sx = np.sqrt(2 * theta[1] * dt)
    sz = np.sqrt(2 * consts.kz_m2_s * dt)
    xc = theta[2] + consts.wind_m_s[0] * dt
    # The trapezoid rule is spectrally accurate for Gaussians (and for the reflected
    # profile on [0, inf), whose z-derivative vanishes at the ground), so a 3-D grid of
    # ~100 points per axis over +-10 sigma is far more accurate than 1e-3.
    xs = np.linspace(xc - 10 * sx, xc + 10 * sx, 101)
    ys = np.linspace(theta[3] - 10 * sx, theta[3] + 10 * sx, 101)
    zs = np.linspace(0.0, theta[4] + 12 * sz, 121)
    X, Y, Z = np.meshgrid(xs, ys, zs, indexing="ij")
    pts = np.stack([X, Y, Z, np.full_like(X, t)], axis=-1)
    c = concentration(theta, pts, consts)
    mass = integrate.trapezoid(integrate.trapezoid(integrate.trapezoid(c, zs), ys), xs)
    assert mass == pytest.approx(theta[0], rel=1e-3)


@settings(max_examples=25, deadline=None)
@given(
    q=st.floats(1.0, 1e4),
    kx=st.floats(1.0, 30.0),
    z0=st.floats(0.0, 5.0),
    dt=st.floats(5.0, 300.0),
    wind=st.floats(-2.0, 2.0),
)
def test_mass_conservation_property(q: float, kx: float, z0: float, dt: float, wind: float) -> None:
    consts = PuffConstants(kz_m2_s=0.2113, wind_m_s=(wind, 0.0, 0.0))
    theta = np.array([q, kx, 0.0, 0.0, z0, 0.0])
    sx = np.sqrt(2 * kx * dt)
    sz = np.sqrt(2 * consts.kz_m2_s * dt)
    xc = wind * dt
    xs = np.linspace(xc - 9 * sx, xc + 9 * sx, 61)
    ys = np.linspace(-9 * sx, 9 * sx, 61)
    zs = np.linspace(0.0, z0 + 10 * sz, 81)
    X, Y, Z = np.meshgrid(xs, ys, zs, indexing="ij")
    c = concentration(theta, np.stack([X, Y, Z, np.full_like(X, dt)], axis=-1), consts)
    mass = integrate.trapezoid(integrate.trapezoid(integrate.trapezoid(c, zs), ys), xs)
    assert mass == pytest.approx(q, rel=1e-3)


@settings(max_examples=50, deadline=None)
@given(
    dx=st.floats(-80.0, 80.0),
    dy=st.floats(0.0, 80.0),
    z=st.floats(0.0, 30.0),
    dt=st.floats(1.0, 300.0),
    wind=st.floats(-2.0, 2.0),
)
def test_symmetry_about_drifting_centre(dx: float, dy: float, z: float, dt: float,
                                        wind: float) -> None:
    """Symmetric in y about y0 and in x about x0 + v*dt (wind along x)."""
    consts = PuffConstants(kz_m2_s=0.2113, wind_m_s=(wind, 0.0, 0.0))
    theta = np.array([1000.0, 12.0, 2.0, 5.0, 1.0, 3.0])
    t = theta[5] + dt
    xc = theta[2] + wind * dt
    pts = np.array([
        [xc + dx, theta[3] + dy, z, t],
        [xc + dx, theta[3] - dy, z, t],
        [xc - dx, theta[3] + dy, z, t],
    ])
    c = concentration(theta, pts, consts)
    assert c[1] == pytest.approx(c[0], rel=1e-12, abs=1e-300)
    assert c[2] == pytest.approx(c[0], rel=1e-12, abs=1e-300)


def test_maximum_drifts_with_the_wind() -> None:
    """The horizontal centre of mass moves with v*dt."""
    consts = PuffConstants(kz_m2_s=0.2113, wind_m_s=(1.5, -0.5, 0.0))
    theta = np.array([1000.0, 12.0, 2.0, 5.0, 0.0, 10.0])
    for t in (30.0, 120.0):
        dt = t - theta[5]
        sx = np.sqrt(2 * theta[1] * dt)
        xs = np.linspace(theta[2] - 8 * sx + 1.5 * dt, theta[2] + 8 * sx + 1.5 * dt, 301)
        ys = np.linspace(theta[3] - 8 * sx - 0.5 * dt, theta[3] + 8 * sx - 0.5 * dt, 301)
        X, Y = np.meshgrid(xs, ys, indexing="ij")
        c = concentration(theta, np.stack([X, Y, np.zeros_like(X), np.full_like(X, t)], -1),
                          consts)
        m = c.sum()
        assert (X * c).sum() / m == pytest.approx(theta[2] + 1.5 * dt, abs=1e-6 * sx + 1e-6)
        assert (Y * c).sum() / m == pytest.approx(theta[3] - 0.5 * dt, abs=1e-6 * sx + 1e-6)


def test_zero_before_and_at_release() -> None:
    theta = THETA.copy()
    theta[5] = 40.0
    pts = np.array([[2.0, 5.0, 3.0, t] for t in (-10.0, 0.0, 39.999, 40.0)])
    assert np.all(concentration(theta, pts, CONSTS) == 0.0)
    assert np.all(sensitivities(theta, pts, CONSTS) == 0.0)
    assert concentration(theta, np.array([2.0, 5.0, 3.0, 41.0]), CONSTS)[0] > 0.0


def test_concentration_positive_and_linear_in_q() -> None:
    pts = _points_near_puff(np.random.default_rng(4), 20, THETA, CONSTS)
    c1 = concentration(THETA, pts, CONSTS)
    t2 = THETA.copy()
    t2[0] *= 3.0
    assert np.all(c1 > 0)
    np.testing.assert_allclose(concentration(t2, pts, CONSTS), 3.0 * c1, rtol=1e-12)


def test_shapes() -> None:
    grid = np.zeros((3, 5, 4))
    grid[..., 3] = 10.0
    assert concentration(THETA, grid, CONSTS).shape == (3, 5)
    assert sensitivities(THETA, grid, CONSTS).shape == (3, 5, 6)
    assert concentration(THETA, np.array([0.0, 0.0, 0.0, 10.0]), CONSTS).shape == (1,)


def test_bad_inputs_raise() -> None:
    with pytest.raises(ValueError, match="4 columns"):
        concentration(THETA, np.zeros((3, 3)), CONSTS)
    with pytest.raises(ValueError, match="kz_m2_s"):
        PuffConstants(kz_m2_s=0.0)
    with pytest.raises(ValueError, match="vertical"):
        PuffConstants(wind_m_s=(1.0, 0.0, 0.5))
    with pytest.raises(ValueError, match="missing"):
        theta_from_mapping({"Q": 1.0})
    with pytest.raises(ValueError, match="unknown"):
        theta_from_mapping({**theta_to_mapping(THETA), "Kz": 1.0})
    with pytest.raises(ValueError, match="finite"):
        theta_from_mapping({**theta_to_mapping(THETA), "Q": float("nan")})


def test_mapping_round_trip() -> None:
    m = theta_to_mapping(THETA)
    assert tuple(m) == THETA_NAMES
    np.testing.assert_array_equal(theta_from_mapping(m), THETA)
