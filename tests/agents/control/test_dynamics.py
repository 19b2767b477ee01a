"""Tests of the double-integrator MILP models (2.24), (2.26)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import expm

from agents.control.dynamics import (
    DoubleIntegrator,
    DoubleIntegratorSpec,
    VehicleModel,
    add_double_integrator,
    double_integrator_matrices,
    reachable_bounds,
)
from agents.control.milp import Milp


@pytest.mark.parametrize("dim", [2, 3])
def test_exact_matrices_match_matrix_exponential(dim: int) -> None:
    dt = 0.7
    a, b = double_integrator_matrices(dt, dim=dim, discretization="exact")
    ac = np.zeros((2 * dim, 2 * dim))
    ac[:dim, dim:] = np.eye(dim)
    bc = np.vstack([np.zeros((dim, dim)), np.eye(dim)])
    big = np.zeros((3 * dim, 3 * dim))
    big[: 2 * dim, : 2 * dim] = ac
    big[: 2 * dim, 2 * dim :] = bc
    e = expm(big * dt)
    np.testing.assert_allclose(a, e[: 2 * dim, : 2 * dim], atol=1e-12)
    np.testing.assert_allclose(b, e[: 2 * dim, 2 * dim :], atol=1e-12)


def test_euler_matrices() -> None:
    a, b = double_integrator_matrices(0.5, dim=2, discretization="euler")
    np.testing.assert_allclose(a, [[1, 0, 0.5, 0], [0, 1, 0, 0.5], [0, 0, 1, 0], [0, 0, 0, 1]])
    np.testing.assert_allclose(b, [[0, 0], [0, 0], [0.5, 0], [0, 0.5]])
    with pytest.raises(ValueError):
        double_integrator_matrices(0.5, dim=4)


@pytest.mark.parametrize("disc", ["exact", "euler"])
def test_model_sizes_and_bounds(disc: str) -> None:
    m = Milp()
    n, dim = 4, 3
    x0 = [1.0, 2.0, 3.0, 1.0, 0.0, -1.0]
    v = add_double_integrator(m, horizon=n, dt_s=1.0, x0=x0, v_max=[8, 8, 2],
                              u_max=3.0, discretization=disc)  # type: ignore[arg-type]
    assert v.pos.shape == (n + 1, dim) and v.vel.shape == (n + 1, dim)  # type: ignore[union-attr]
    assert v.ctrl.shape == (n, dim) and v.horizon == n and v.dim == dim
    assert m.num_cols == 2 * (n + 1) * dim + n * dim
    assert m.num_rows == 2 * n * dim
    assert m.num_integer == 0
    lo, hi = m.bounds(v.pos[0])
    np.testing.assert_array_equal(lo, x0[:3])
    np.testing.assert_array_equal(hi, x0[:3])
    lo, hi = m.bounds(v.vel[2])  # type: ignore[index]
    np.testing.assert_allclose(hi, [7.0, 6.0, 2.0])  # v0 + 2 dt u_max, clipped at v_max
    lo, hi = m.bounds(v.ctrl)
    np.testing.assert_array_equal(hi, np.full((n, dim), 3.0))
    a, rlb, rub = m.dense()
    np.testing.assert_array_equal(rlb, 0.0)
    np.testing.assert_array_equal(rub, 0.0)


@pytest.mark.parametrize("disc", ["exact", "euler"])
@pytest.mark.parametrize("dim", [2, 3])
def test_prediction_matches_matrices(disc: str, dim: int) -> None:
    """Fix a control sequence; the MILP's states must equal A x + B u rollouts."""
    rng = np.random.default_rng(dim)
    model = DoubleIntegrator(DoubleIntegratorSpec(v_max_m_s=8.0, u_max_m_s2=3.0, dim=dim),
                             discretization=disc)  # type: ignore[arg-type]
    assert isinstance(model, VehicleModel)
    x0 = np.concatenate([rng.uniform(-5, 5, dim), rng.uniform(-2, 2, dim)])
    u = rng.uniform(-1, 1, (5, dim))
    m = Milp()
    v = model.add_to(m, horizon=5, dt_s=0.5, x0=x0)
    m.set_bounds(v.ctrl, lb=u, ub=u)
    r = m.solve(time_limit_s=5.0)
    assert r.status == "optimal" and r.x is not None
    x = x0.copy()
    for k in range(5):
        x = model.step(x, u[k], 0.5)
        np.testing.assert_allclose(r.x[v.pos[k + 1]], x[:dim], atol=1e-7)
        np.testing.assert_allclose(r.x[v.vel[k + 1]], x[dim:], atol=1e-7)  # type: ignore[index]


def test_reachable_bounds_contain_random_rollouts() -> None:
    rng = np.random.default_rng(3)
    vm, um, dt = np.array([8.0, 8.0]), np.array([3.0, 3.0]), 1.0
    x0 = np.array([0.0, 0.0, 7.5, -8.0])
    for disc in ("exact", "euler"):
        plo, phi, vlo, vhi = reachable_bounds(x0, horizon=6, dt_s=dt, v_max=vm, u_max=um,
                                              discretization=disc)  # type: ignore[arg-type]
        a, b = double_integrator_matrices(dt, dim=2, discretization=disc)  # type: ignore[arg-type]
        for _ in range(300):
            x = x0.copy()
            for k in range(6):
                u = rng.uniform(-um, um)
                xn = a @ x + b @ u
                xn[2:] = np.clip(xn[2:], -vm, vm)  # enforce the velocity box
                u = (xn[2:] - x[2:]) / dt
                x = a @ x + b @ u
                assert np.all(x[:2] >= plo[k + 1] - 1e-9) and np.all(x[:2] <= phi[k + 1] + 1e-9)
                assert np.all(x[2:] >= vlo[k + 1] - 1e-9) and np.all(x[2:] <= vhi[k + 1] + 1e-9)


def test_overspeed_initial_state_stays_feasible() -> None:
    m = Milp()
    v = add_double_integrator(m, horizon=3, dt_s=1.0, x0=[0, 0, 15.0, 0], v_max=8.0,
                              u_max=3.0)
    _, hi = m.bounds(v.vel[:, 0])  # type: ignore[index]
    np.testing.assert_allclose(hi, [15.0, 12.0, 9.0, 8.0])
    assert m.solve(time_limit_s=5.0).status == "optimal"


def test_domain_box_intersects_reach() -> None:
    m = Milp()
    v = add_double_integrator(m, horizon=3, dt_s=1.0, x0=[0, 0, 0, 0], v_max=8.0,
                              u_max=3.0, pos_lb=[-1.0, -100.0], pos_ub=[1.0, 100.0])
    lo, hi = m.bounds(v.pos[3])
    np.testing.assert_allclose(lo, [-1.0, -13.0])  # v capped at 8: 1.5 + 4.5 + 7
    np.testing.assert_allclose(hi, [1.0, 13.0])


def test_spec_validation_and_from_spec() -> None:
    with pytest.raises(ValueError):
        DoubleIntegratorSpec(v_max_m_s=-1.0)
    with pytest.raises(ValueError):
        DoubleIntegratorSpec(v_max_m_s=(1.0, 2.0), dim=3)

    class _Q:
        v_max_m_s = 10.0
        u_max_m_s2 = 2.0

    s = DoubleIntegratorSpec.from_spec(_Q(), dim=2)
    np.testing.assert_array_equal(s.v_max, [10.0, 10.0])
    np.testing.assert_array_equal(s.u_max, [2.0, 2.0])
