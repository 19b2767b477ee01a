"""Waypoint following term (4.6)."""

from __future__ import annotations

import numpy as np
import pytest

from agents.control.distance import linear_distance
from agents.control.dynamics import DoubleIntegrator, DoubleIntegratorSpec
from agents.control.problem import SubsystemProblem
from agents.control.terms.effort import add_effort
from agents.control.terms.waypoints import TERM, add_waypoints

QUAD = DoubleIntegrator(DoubleIntegratorSpec(v_max_m_s=8.0, u_max_m_s2=3.0, dim=3))


def test_moves_toward_own_waypoint_only() -> None:
    states = [np.zeros(6), np.array([0.0, 50.0, 0.0, 0.0, 0.0, 0.0])]
    prob = SubsystemProblem.build([QUAD, QUAD], states, horizon=5, dt_s=1.0, n_d=8)
    wp = np.array([30.0, 0.0, 0.0])
    d = add_waypoints(prob, [wp, None], weight=2.0)
    add_effort(prob, weight=1e-3)
    assert d[1] is None and d[0] is not None and d[0].shape == (6,)
    res = prob.solve(time_limit_s=5.0)
    assert res.status == "optimal"
    plan = prob.positions(res.x)
    dist = np.linalg.norm(plan[0] - wp, axis=1)
    assert np.all(np.diff(dist) < 0)  # closer every step
    assert plan[0, -1, 0] > 20.0  # full acceleration: 1.5, 6, 13.5, ... m
    # the vehicle without a waypoint has no reason to move
    np.testing.assert_allclose(plan[1], np.repeat(plan[1][:1], 6, axis=0), atol=1e-6)
    # the distance columns equal the linearized distance at the optimum, J1 = q1 sum d
    np.testing.assert_allclose(res.x[d[0]], linear_distance(plan[0] - wp, n_d=8), atol=1e-6)
    assert prob.term_values(res.x)[TERM] == pytest.approx(2.0 * res.x[d[0]].sum())


def test_rejects_bad_waypoints() -> None:
    prob = SubsystemProblem.build([QUAD], [np.zeros(6)], horizon=2, dt_s=1.0)
    with pytest.raises(ValueError):
        add_waypoints(prob, [np.array([1.0, 2.0])])
    with pytest.raises(ValueError):
        add_waypoints(prob, [None, None])
