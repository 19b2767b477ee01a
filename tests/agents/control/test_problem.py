"""Tests of the subsystem MPC skeleton."""

from __future__ import annotations

import numpy as np
import pytest

from agents.control.dynamics import DoubleIntegrator, DoubleIntegratorSpec
from agents.control.problem import SubsystemProblem
from agents.control.terms.effort import add_effort


def _quad(dim: int = 2, disc: str = "exact") -> DoubleIntegrator:
    return DoubleIntegrator(DoubleIntegratorSpec(v_max_m_s=8.0, u_max_m_s2=3.0, dim=dim),
                            discretization=disc)  # type: ignore[arg-type]


def test_build_two_vehicles_sizes() -> None:
    n, dim = 4, 3
    prob = SubsystemProblem.build([_quad(3), _quad(3, "euler")],
                                  [np.zeros(6), np.r_[10.0, 0, 0, 0, 0, 0]],
                                  horizon=n, dt_s=1.0)
    per = 2 * (n + 1) * dim + n * dim
    assert prob.milp.num_cols == 2 * per
    assert prob.milp.num_rows == 2 * (2 * n * dim)
    assert prob.num_vehicles == 2 and prob.dim == 3 and prob.own is prob.vehicles[0]
    assert prob.pairs() == [(0, 1)]
    assert prob.vehicles[1].pos.min() == per  # own vehicle's columns come first


def test_mixed_dimensions_rejected() -> None:
    with pytest.raises(ValueError):
        SubsystemProblem.build([_quad(2), _quad(3)], [np.zeros(4), np.zeros(6)],
                               horizon=2, dt_s=1.0)
    with pytest.raises(ValueError):
        SubsystemProblem.build([_quad(2)], [], horizon=2, dt_s=1.0)


def test_effort_hand_checkable_optimum() -> None:
    """Reach x = 3 at k = 2 from rest (dt = 1, exact): 1.5 u0 + 0.5 u1 = 3.

    min |u0| + |u1| gives u0 = 2, u1 = 0 (|u0| <= 3), cost q_u * 2.
    """
    prob = SubsystemProblem.build([_quad(2)], [np.zeros(4)], horizon=2, dt_s=1.0)
    v = prob.own
    prob.milp.set_bounds(v.pos[2], lb=[3.0, 0.0], ub=[3.0, 0.0])
    t = add_effort(prob, weight=0.5)
    assert t.size == 4  # one auxiliary per input and step
    assert prob.milp.num_rows == 8 + 8
    r = prob.solve(time_limit_s=5.0)
    assert r.status == "optimal" and r.x is not None
    np.testing.assert_allclose(prob.controls(r.x), [[2.0, 0.0], [0.0, 0.0]], atol=1e-7)
    assert r.objective == pytest.approx(1.0)
    assert prob.term_values(r.x) == {"effort": pytest.approx(1.0)}
    np.testing.assert_allclose(prob.positions(r.x)[0, :, 0], [0.0, 1.0, 3.0], atol=1e-7)
    np.testing.assert_allclose(prob.velocities(r.x)[0, :, 0], [0.0, 2.0, 2.0], atol=1e-7)


def test_effort_euler_differs() -> None:
    # Euler: p2 = p0 + dt v0 + dt v1 = u0 -> u0 = 3 for x = 3
    prob = SubsystemProblem.build([_quad(2, "euler")], [np.zeros(4)], horizon=2, dt_s=1.0)
    prob.milp.set_bounds(prob.own.pos[2], lb=[3.0, 0.0], ub=[3.0, 0.0])
    add_effort(prob, weight=1.0)
    r = prob.solve(time_limit_s=5.0)
    assert r.x is not None
    assert prob.controls(r.x)[0, 0] == pytest.approx(3.0)
    assert r.objective == pytest.approx(3.0)


def test_effort_selected_vehicles_only() -> None:
    prob = SubsystemProblem.build([_quad(2), _quad(2)], [np.zeros(4), np.zeros(4)],
                                  horizon=3, dt_s=1.0)
    t = add_effort(prob, weight=1.0, vehicles=[1])
    assert t.size == 3 * 2
    with pytest.raises(ValueError):
        add_effort(prob, weight=-1.0)
