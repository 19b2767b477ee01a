"""Vehicle motion models (thesis 2.23-2.28, Table 3.1)."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest
from scipy.linalg import expm

from agents.vehicles import (
    FixedWingSpec,
    QuadrotorSpec,
    double_integrator_euler,
    double_integrator_exact,
    simulate_euler,
)


def test_table_3_1_defaults_and_degree_conversion() -> None:
    q = QuadrotorSpec()
    assert (q.v_max_m_s, q.u_max_m_s2) == (10.0, 3.0)
    fw = FixedWingSpec()
    assert fw.speed_m_s == 18.0 and fw.vz_max_m_s == 2.0 and fw.uz_max_m_s2 == 0.16
    assert fw.omega_max_rad_s == pytest.approx(9.0 * math.pi / 180.0)
    assert fw.uomega_max_rad_s2 == pytest.approx(0.3 * math.pi / 180.0)
    assert fw.input_bounds()[1][1] == pytest.approx(0.005235988, rel=1e-6)


def test_quadrotor_euler_step_matches_2_24() -> None:
    q = QuadrotorSpec()
    x = np.array([1.0, 2.0, 3.0, 4.0, -5.0, 6.0])
    u = np.array([0.5, -1.0, 2.0])
    nxt = q.euler_step(x, u, 2.0)
    np.testing.assert_allclose(nxt[:3], x[:3] + 2.0 * x[3:])
    np.testing.assert_allclose(nxt[3:], x[3:] + 2.0 * u)
    a, b = double_integrator_euler(2.0)
    np.testing.assert_allclose(a @ x + b @ u, nxt)


def test_exact_discretization_matches_matrix_exponential() -> None:
    dt = 0.7
    ac = np.zeros((6, 6))
    ac[0:3, 3:6] = np.eye(3)
    bc = np.vstack([np.zeros((3, 3)), np.eye(3)])
    aug = np.zeros((9, 9))
    aug[:6, :6] = ac
    aug[:6, 6:] = bc
    e = expm(aug * dt)
    a, b = double_integrator_exact(dt)
    np.testing.assert_allclose(a, e[:6, :6], atol=1e-12)
    np.testing.assert_allclose(b, e[:6, 6:], atol=1e-12)


def test_fixed_wing_euler_step_matches_2_28() -> None:
    fw = FixedWingSpec()
    x = np.array([10.0, -3.0, 20.0, 0.3, 1.0, 0.05])
    u = np.array([0.1, -0.004])
    nxt = fw.euler_step(x, u, 2.0)
    exp = x + 2.0 * np.array([18 * math.cos(0.3), 18 * math.sin(0.3), 1.0, 0.05, 0.1, -0.004])
    np.testing.assert_allclose(nxt, exp)


@pytest.mark.parametrize("spec", [QuadrotorSpec(), FixedWingSpec()])
def test_casadi_step_equals_numpy_step(spec: QuadrotorSpec | FixedWingSpec) -> None:
    rng = np.random.default_rng(3)
    xs = ca.SX.sym("x", 6)
    us = ca.SX.sym("u", spec.n_u)
    f = ca.Function("f", [xs, us], [spec.euler_step_casadi(xs, us, 1.5)])
    for _ in range(5):
        x = rng.normal(size=6)
        u = rng.normal(size=spec.n_u)
        np.testing.assert_allclose(np.asarray(f(x, u)).ravel(), spec.euler_step(x, u, 1.5),
                                   rtol=1e-12, atol=1e-12)


def test_simulate_euler_rolls_out_and_checks_shapes() -> None:
    q = QuadrotorSpec()
    us = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    xs = simulate_euler(q, np.zeros(6), us, 2.0)
    np.testing.assert_allclose(xs[-1], [4.0, 0, 0, 2.0, 0, 0])
    with pytest.raises(ValueError, match="controls"):
        simulate_euler(q, np.zeros(6), np.zeros((2, 2)), 2.0)
    with pytest.raises(ValueError, match="x0"):
        simulate_euler(q, np.zeros(5), us, 2.0)


def test_invalid_limits_raise() -> None:
    with pytest.raises(ValueError, match="v_max_m_s"):
        QuadrotorSpec(v_max_m_s=0.0)
    with pytest.raises(ValueError, match="omega_max_rad_s"):
        FixedWingSpec(omega_max_rad_s=-1.0)
