"""Connectivity (2.39): penalties count out-of-range directions / excess distance."""

from __future__ import annotations

import numpy as np
import pytest

from agents.control.distance import directions, linear_distance, lower_factor
from agents.control.dynamics import DoubleIntegrator, DoubleIntegratorSpec
from agents.control.problem import SubsystemProblem
from agents.control.terms.connectivity import add_connectivity

D_COM = 20.0


def _pair(dim: int, gap: float) -> SubsystemProblem:
    m = DoubleIntegrator(DoubleIntegratorSpec(v_max_m_s=8.0, u_max_m_s2=3.0, dim=dim))
    xb = np.zeros(2 * dim)
    xb[0] = gap
    return SubsystemProblem.build([m, m], [np.zeros(2 * dim), xb], horizon=1, dt_s=1.0)


def _fix(prob: SubsystemProblem, pa: np.ndarray, pb: np.ndarray) -> None:
    for v, p in zip(prob.vehicles, (pa, pb)):
        prob.milp.set_bounds(v.pos[1], lb=p, ub=p)


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("off", [[0.0, 0.0, 0.0], [1.2, -1.4, 0.7], [1.5, 1.5, 1.5]])
def test_binary_counts_out_of_range_directions(dim: int, off: list[float]) -> None:
    prob = _pair(dim, 20.0)
    links = add_connectivity(prob, d_com_m=D_COM, weight=10.0)
    assert links.b_dir.shape[2] == directions(dim, 8).shape[0]
    pa = np.zeros(dim)
    pb = np.zeros(dim)
    pb[0] = 20.0
    pb = pb + np.asarray(off[:dim])
    _fix(prob, pa, pb)
    res = prob.solve(time_limit_s=5.0)
    assert res.status == "optimal" and res.x is not None
    n_out = int(np.sum(directions(dim, 8) @ (pb - pa) > D_COM + 1e-9))
    assert prob.term_values(res.x)["connectivity"] == pytest.approx(10.0 * n_out)


@pytest.mark.parametrize("dim", [2, 3])
def test_slack_is_excess_linear_distance(dim: int) -> None:
    for shift in (-1.5, 0.0, 1.5):
        prob = _pair(dim, 20.0)
        add_connectivity(prob, d_com_m=D_COM, weight=3.0, mode="slack")
        pb = np.zeros(dim)
        pb[0] = 20.0 + shift
        pb[1] = 1.0
        _fix(prob, np.zeros(dim), pb)
        res = prob.solve(time_limit_s=5.0)
        assert res.x is not None
        excess = max(0.0, float(linear_distance(pb, n_d=8)) - D_COM)
        assert prob.term_values(res.x)["connectivity"] == pytest.approx(3.0 * excess, abs=1e-7)


def test_conservative_radius_and_pruning() -> None:
    prob = _pair(3, 20.0)
    add_connectivity(prob, d_com_m=D_COM, weight=1.0, mode="slack", conservative=True)
    pb = np.array([18.6, 0.0, 0.0])
    _fix(prob, np.zeros(3), pb)
    res = prob.solve(time_limit_s=5.0)
    assert res.x is not None
    want = 18.6 - D_COM * lower_factor(3, 8)
    assert prob.term_values(res.x)["connectivity"] == pytest.approx(want)
    near = _pair(2, 1.0)
    links = add_connectivity(near, d_com_m=D_COM, weight=1.0)
    assert links.safe.all() and near.milp.num_integer == 0
    far = _pair(2, 100.0)
    links = add_connectivity(far, d_com_m=D_COM, weight=2.0)
    assert links.unavoidable.all()
    res = far.solve(time_limit_s=5.0)
    assert res.x is not None
    # directions always out of range add a constant; which ones may vary is counted
    assert far.term_values(res.x)["connectivity"] >= 2.0
