"""Target observation / CMOMMT (2.35)-(2.38) and goal points, hand-checkable cases."""

from __future__ import annotations

import numpy as np
import pytest

from agents.control.distance import linear_distance
from agents.control.dynamics import DoubleIntegrator, DoubleIntegratorSpec
from agents.control.problem import SubsystemProblem
from agents.control.terms.effort import add_effort
from agents.control.terms.targets import (
    add_goal_points,
    add_target_observation,
    predict_constant_velocity,
)

ROBOT = DoubleIntegrator(DoubleIntegratorSpec(v_max_m_s=200.0, u_max_m_s2=50.0, dim=2))
R1 = 2600.0


def _problem(states, n: int = 5) -> SubsystemProblem:
    return SubsystemProblem.build([ROBOT] * len(states), states, horizon=n, dt_s=1.0)


def _solve(prob: SubsystemProblem) -> np.ndarray:
    res = prob.solve(time_limit_s=10.0)
    assert res.status == "optimal", res.message
    assert res.x is not None
    assert prob.milp.max_violation(res.x) < 1e-6
    return res.x


def test_one_robot_one_target_within_r1_is_observed() -> None:
    prob = _problem([[0, 0, 0, 0]])
    tv = add_target_observation(prob, [[1000.0, 0.0]], radius_m=R1, weight_unobserved=1000,
                                weight_distance=1.0)
    add_effort(prob, weight=0.01)
    x = _solve(prob)
    assert tv.s.shape == (1, 6) and tv.b.shape == (1, 1, 6)
    assert np.all(tv.observed(x))
    np.testing.assert_allclose(x[tv.b], 1.0)
    np.testing.assert_allclose(x[tv.h], 0.0, atol=1e-6)
    assert prob.term_values(x)["targets.unobserved"] == pytest.approx(0.0, abs=1e-6)
    np.testing.assert_allclose(prob.controls(x), 0.0, atol=1e-6)  # nothing to do


def test_unreachable_target_pulls_at_full_acceleration() -> None:
    n = 3
    prob = _problem([[0, 0, 0, 0]], n=n)
    tv = add_target_observation(prob, [[10000.0, 0.0]], radius_m=R1, weight_unobserved=1000,
                                weight_distance=1.0)
    x = _solve(prob)
    assert not np.any(tv.observed(x))
    # h = s d = d_lin(p_k - target) at every step, and the robot heads +x at u_max
    pos = prob.positions(x)[0]
    np.testing.assert_allclose(x[tv.h][0, 0], linear_distance(pos - [10000.0, 0.0], n_d=8),
                               atol=1e-6)
    np.testing.assert_allclose(prob.controls(x)[:, 0], 50.0, atol=1e-6)
    # objective: q_delta (N+1) + sum_k d_k with d_k = 10000 - 25 k^2
    expect = 1000 * (n + 1) + sum(10000 - 25.0 * k * k for k in range(n + 1))
    assert prob.milp.objective_value(x) == pytest.approx(expect, rel=1e-9)


def test_second_robot_goes_for_the_unobserved_target() -> None:
    # robot 0 observes target 0; target 1 is 3000 from robot 1 and nobody's.
    prob = _problem([[0, 0, 0, 0], [0, 5000, 0, 0]])
    tv = add_target_observation(prob, [[500.0, 0.0], [0.0, 8000.0]], radius_m=R1,
                                weight_unobserved=1000, weight_distance=1.0)
    add_effort(prob, weight=0.01)
    x = _solve(prob)
    u = prob.controls(x, vehicle=1)
    assert u[0, 1] == pytest.approx(50.0, abs=1e-6)  # robot 1 accelerates toward target 1
    obs = tv.observed(x)
    assert np.all(obs[0])  # target 0 stays observed
    assert not obs[1, 0] and obs[1, -1]  # target 1 caught by the end of the horizon
    # (2.38) pulls every robot toward an unobserved target (h sums over robots):
    # robot 0 drifts toward target 1 too, but only as far as keeps target 0 in view.
    pos0 = prob.positions(x)[0]
    assert np.all(np.hypot(*(pos0 - [500.0, 0.0]).T) <= R1)


def test_conservative_radius_counts_only_real_observations() -> None:
    # Target at Euclidean 2500 < R1 along an axis: d_lin = 2500; the conservative
    # test radius is 2600 cos(pi/8) = 2402 < 2500.
    for conservative, observed0 in ((False, True), (True, False)):
        prob = _problem([[0, 0, 0, 0]], n=2)
        tv = add_target_observation(prob, [[2500.0, 0.0]], radius_m=R1, weight_unobserved=1000,
                                    weight_distance=1.0, conservative=conservative)
        x = _solve(prob)
        assert bool(tv.observed(x)[0, 0]) is observed0
        assert tv.observed(x)[0, -1]  # the robot can close the 98 m in 2 steps


def test_moving_target_prediction() -> None:
    tr = predict_constant_velocity([[0.0, 0.0], [10.0, 5.0]], [[100.0, 0.0], [0.0, -50.0]],
                                   horizon=3, dt_s=2.0)
    assert tr.shape == (2, 4, 2)
    np.testing.assert_allclose(tr[0, 3], [600.0, 0.0])
    np.testing.assert_allclose(tr[1, 2], [10.0, -195.0])
    # A target escaping at 150 m/s from a robot at rest 2300 m away leaves R1 in
    # the prediction unless the robot follows; the MPC follows.
    prob = _problem([[0, 0, 0, 0]])
    traj = predict_constant_velocity([[2300.0, 0.0]], [[150.0, 0.0]], horizon=5, dt_s=1.0)
    tv = add_target_observation(prob, traj, radius_m=R1, weight_unobserved=1000,
                                weight_distance=1.0, conservative=False)
    x = _solve(prob)
    assert np.all(tv.observed(x))
    assert prob.controls(x)[0, 0] > 0


def test_goal_points_cooperative_assignment() -> None:
    prob = _problem([[0, 0, 0, 0], [1000, 0, 0, 0]], n=5)
    goals = np.array([[1300.0, 0.0], [-300.0, 0.0]])  # each near the other vehicle's side
    tv = add_goal_points(prob, goals, radius_m=50.0, weight_unvisited=1000.0,
                         weight_distance=1.0)
    add_effort(prob, weight=0.01)
    x = _solve(prob)
    assert not isinstance(tv, list)
    u0, u1 = prob.controls(x, 0), prob.controls(x, 1)
    assert u0[0, 0] < 0 < u1[0, 0]  # vehicle 0 takes goal 1 (left), vehicle 1 goal 0 (right)
    assert np.all(tv.observed(x)[:, -1])  # both occupied by the end


def test_goal_points_assigned_minimize_own_distance() -> None:
    prob = _problem([[0, 0, 0, 0], [1000, 0, 0, 0]], n=3)
    out = add_goal_points(prob, [[0.0, 3000.0]], radius_m=10.0, assignment=[0, None],
                          weight_distance=1.0)
    assert isinstance(out, list) and out[1] is None and out[0] is not None
    x = _solve(prob)
    assert prob.controls(x, 0)[0, 1] == pytest.approx(50.0, abs=1e-6)
    assert x[out[0]][0] == pytest.approx(3000.0)


def test_validation() -> None:
    prob = _problem([[0, 0, 0, 0]], n=2)
    with pytest.raises(ValueError):
        add_target_observation(prob, np.zeros((1, 5, 2)), radius_m=R1, weight_unobserved=1,
                               weight_distance=1)
    with pytest.raises(ValueError):
        add_target_observation(prob, [[0.0, 0.0]], radius_m=-1.0, weight_unobserved=1,
                               weight_distance=1)
    empty = add_target_observation(prob, np.zeros((0, 2)), radius_m=R1, weight_unobserved=1,
                                   weight_distance=1)
    assert empty.s.shape == (0, 3)
