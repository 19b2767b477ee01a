"""Effort term: the L1 norm of the inputs is what is charged."""

from __future__ import annotations

import numpy as np
import pytest

from agents.control.dynamics import DoubleIntegrator, DoubleIntegratorSpec
from agents.control.problem import SubsystemProblem
from agents.control.terms.effort import add_effort


def test_effort_value_is_weighted_l1_of_inputs() -> None:
    model = DoubleIntegrator(DoubleIntegratorSpec(dim=3))
    prob = SubsystemProblem.build([model], [np.zeros(6)], horizon=3, dt_s=1.0)
    u = np.array([[1.0, -2.0, 0.5], [0.0, 3.0, -1.0], [-0.25, 0.0, 0.0]])
    prob.milp.set_bounds(prob.own.ctrl, lb=u, ub=u)
    add_effort(prob, weight=0.1)
    r = prob.solve(time_limit_s=5.0)
    assert r.status == "optimal" and r.x is not None
    assert prob.term_values(r.x)["effort"] == pytest.approx(0.1 * np.abs(u).sum())
    assert r.objective == pytest.approx(0.1 * np.abs(u).sum())
