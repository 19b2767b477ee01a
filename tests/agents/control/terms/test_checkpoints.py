"""Checkpoint patrol term (4.2)-(4.8) on hand-checkable instances."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from agents.control.distance import add_distance, linear_distance, lower_factor
from agents.control.dynamics import DoubleIntegrator, DoubleIntegratorSpec
from agents.control.problem import SubsystemProblem
from agents.control.terms.checkpoints import (
    TERM_PENALTY,
    Checkpoints,
    add_checkpoints,
    advance_penalties,
    mark_done,
    visit_radius_m,
)

QUAD = DoubleIntegrator(DoubleIntegratorSpec(v_max_m_s=8.0, u_max_m_s2=3.0, dim=3))


def _solve(states, cps, *, horizon=3, **kw):
    prob = SubsystemProblem.build([QUAD] * len(states), states, horizon=horizon, dt_s=1.0, n_d=8)
    cv = add_checkpoints(prob, cps, d_check_m=5.0, **kw)
    res = prob.solve(time_limit_s=10.0, mip_rel_gap=0.0)
    assert res.status == "optimal"
    return prob, cv, res.x


def test_model_size_and_fixed_initial_penalty() -> None:
    prob = SubsystemProblem.build([QUAD], [np.zeros(6)], horizon=2, dt_s=1.0, n_d=8)
    cols0, rows0, bins0 = prob.milp.num_cols, prob.milp.num_rows, prob.milp.num_integer
    cps = Checkpoints.make([[3.0, 0.0, 0.0]], [7.0])
    cv = add_checkpoints(prob, cps, d_check_m=5.0)
    assert cv is not None
    # d, b, s, h, p over k = 0..2 plus p_m
    assert prob.milp.num_cols - cols0 == 5 * 3 + 1
    assert prob.milp.num_integer - bins0 == 3  # only the visit binaries b are integer
    lb, ub = prob.milp.bounds(cv.penalty)
    assert lb[0, 0] == ub[0, 0] == 7.0  # p^0 is the current penalty
    np.testing.assert_allclose(ub[0], [7.0, 8.0, 9.0])  # p^k <= p^0 + k dp
    # the distance rows are the distance module's business: count them on a twin
    twin = SubsystemProblem.build([QUAD], [np.zeros(6)], horizon=2, dt_s=1.0, n_d=8)
    r_twin = twin.milp.num_rows
    add_distance(twin.milp, twin.vehicles[0].pos, np.array([3.0, 0.0, 0.0]), n_d=8)
    dist_rows = twin.milp.num_rows - r_twin
    # 2 visit implications (the one at k = 0 always holds: the vehicle is already
    # within the radius, so Big-M skips it), 3 (2.36), 3 (4.3), 2 (4.4), 2 (4.5)
    assert prob.milp.num_rows - rows0 - dist_rows == 2 + 3 + 3 + 2 + 2


def test_vehicle_at_checkpoint_visits_and_resets_penalty() -> None:
    # at rest 3 m from the checkpoint: inside the conservative radius at k = 0
    cps = Checkpoints.make([[0.0, 0.0, 0.0]], [10.0])
    prob, cv, x = _solve([np.array([3.0, 0, 0, 0, 0, 0])], cps)
    assert cv is not None
    p = x[cv.penalty][0]
    assert p[0] == pytest.approx(10.0) and p[1] == pytest.approx(0.0, abs=1e-6)
    assert round(x[cv.visit][0, 0, 0]) == 1
    # every step is a visit or costs nothing: h = s p = 0 throughout (J3 = 0)
    np.testing.assert_allclose(x[cv.held][0], 0.0, atol=1e-6)
    assert np.all(p[1:] <= 1.0 + 1e-6)
    assert x[cv.p_max] == pytest.approx(10.0)  # p_m >= p^0 (4.5)
    assert prob.terms[TERM_PENALTY].data["vars"] is cv


def test_unreachable_checkpoint_grows_with_priority() -> None:
    cps = Checkpoints.make([[200.0, 0.0, 0.0], [-200.0, 0.0, 0.0]], [10.0, 4.0],
                           priorities=[1.0, 2.5])
    _, cv, x = _solve([np.zeros(6)], cps, delta_p=2.0)
    assert cv is not None
    np.testing.assert_allclose(x[cv.penalty][0], [10, 12, 14, 16], atol=1e-6)
    np.testing.assert_allclose(x[cv.penalty][1], [4, 9, 14, 19], atol=1e-6)  # 2.5 * 2 per step
    assert np.all(x[cv.visit] < 0.5)
    assert x[cv.p_max] == pytest.approx(19.0)
    # h = s p when nothing is visited
    np.testing.assert_allclose(x[cv.held], x[cv.penalty], atol=1e-6)


def test_visit_later_in_horizon_resets_at_next_step() -> None:
    # 10 m away at rest: reachable within 4 m after 2 steps (1.5 + 4.5 = 6 m)
    cps = Checkpoints.make([[10.0, 0.0, 0.0]], [5.0])
    _, cv, x = _solve([np.zeros(6)], cps, horizon=4)
    assert cv is not None
    b = np.round(x[cv.visit][0, 0]).astype(int)
    k_first = int(np.argmax(b))
    assert b[k_first] == 1 and k_first == 2
    p = x[cv.penalty][0]
    np.testing.assert_allclose(p[: k_first + 1], 5.0 + np.arange(k_first + 1), atol=1e-6)
    assert p[k_first + 1] == pytest.approx(0.0, abs=1e-6)


def test_two_vehicles_share_the_work() -> None:
    # each vehicle sits next to one checkpoint: both are visited, no double visits needed
    cps = Checkpoints.make([[0.0, 0.0, 0.0], [50.0, 0.0, 0.0]], [10.0, 10.0])
    states = [np.array([2.0, 0, 0, 0, 0, 0]), np.array([48.0, 0, 0, 0, 0, 0])]
    _, cv, x = _solve(states, cps)
    assert cv is not None
    np.testing.assert_allclose(x[cv.penalty][:, 1], 0.0, atol=1e-6)
    np.testing.assert_allclose(x[cv.held], 0.0, atol=1e-6)
    b = np.round(x[cv.visit])
    assert b[0, 0, 0] == 1 and b[1, 1, 0] == 1


def test_done_checkpoints_are_left_out() -> None:
    done = mark_done([0.1, 5.0], c_max=1.0)
    np.testing.assert_array_equal(done, [True, False])
    cps = Checkpoints.make([[0.0, 0.0, 0.0], [100.0, 0, 0]], [50.0, 1.0], done=done)
    _, cv, x = _solve([np.array([1.0, 0, 0, 0, 0, 0])], cps)
    assert cv is not None
    np.testing.assert_array_equal(cv.active, [1])
    assert cv.visit.shape == (1, 1, 4)
    assert x[cv.p_max] == pytest.approx(4.0)  # the done checkpoint's 50 does not count
    all_done = Checkpoints.make([[0.0, 0.0, 0.0]], [5.0], done=[True])
    prob = SubsystemProblem.build([QUAD], [np.zeros(6)], horizon=2, dt_s=1.0)
    assert add_checkpoints(prob, all_done, d_check_m=5.0) is None


def test_literal_radius_counts_false_visits_conservative_does_not() -> None:
    # 5.5 m along the space diagonal: d_lin = sqrt(2/3) * 5.5 = 4.49 <= 5 = d_check
    p = 5.5 / math.sqrt(3.0) * np.ones(3)
    assert float(linear_distance(p, n_d=8)) < 5.0 < float(np.linalg.norm(p))
    cps = Checkpoints.make([[0.0, 0.0, 0.0]], [10.0])
    state = np.r_[p, 0.0, 0.0, 0.0]
    # horizon 1: the vehicle cannot get closer than 5.5 - 1.5 m, so only k = 0 matters
    _, lit, x_lit = _solve([state], cps, horizon=1, conservative=False)
    _, con, x_con = _solve([state], cps, horizon=1, conservative=True)
    assert lit is not None and con is not None
    assert round(x_lit[lit.visit][0, 0, 0]) == 1  # the literal model "visits" at 5.5 m
    assert round(x_con[con.visit][0, 0, 0]) == 0
    assert con.radius_m == pytest.approx(lower_factor(3, 8) * 5.0)


@settings(max_examples=15, deadline=None)
@given(
    pos=st.lists(st.floats(-25, 25), min_size=3, max_size=3),
    vel=st.lists(st.floats(-6, 6), min_size=3, max_size=3),
    margin=st.sampled_from([0.0, 0.5]),
)
def test_planned_visits_are_euclidean_visits(pos, vel, margin) -> None:
    cps = Checkpoints.make([[0.0, 0.0, 0.0], [12.0, 12.0, 12.0], [-10.0, 10.0, -10.0]],
                           [10.0, 8.0, 3.0])
    prob, cv, x = _solve([np.r_[pos, vel]], cps, horizon=4, margin_m=margin)
    assert cv is not None
    planned = prob.positions(x)[0]  # (K, 3)
    b = np.round(x[cv.visit][0]) > 0.5  # (C, K)
    for c, k in zip(*np.nonzero(b)):
        d = float(np.linalg.norm(planned[k] - cps.positions_m[c]))
        # the current instant is the plant's rule exactly (no margin needed)
        assert d <= (5.0 if k == 0 else 5.0 - margin) + 1e-6
    # ... and at k = 0 the model visits exactly where the plant does
    d0 = np.linalg.norm(cps.positions_m - np.asarray(pos)[None], axis=1)
    np.testing.assert_array_equal(b[:, 0], d0 <= 5.0)
    np.testing.assert_array_equal(cv.now[0], d0 <= 5.0)


def test_current_instant_visit_is_the_plants_euclidean_one() -> None:
    # 4.8 m along the space diagonal: the plant counts the visit (4.8 <= 5), but
    # the conservative radius of later steps (0.8165 * 4.5 = 3.67 m on the
    # linearized distance 3.92 m) would not: k = 0 uses the exact distance
    p = 4.8 / math.sqrt(3.0) * np.ones(3)
    cps = Checkpoints.make([[0.0, 0.0, 0.0]], [10.0])
    assert float(linear_distance(p, n_d=8)) > visit_radius_m(5.0, dim=3, n_d=8, margin_m=0.5)
    _, cv, x = _solve([np.r_[p, 0.0, 0.0, 0.0]], cps, horizon=2, margin_m=0.5)
    assert cv is not None and cv.now[0, 0]
    assert round(x[cv.visit][0, 0, 0]) == 1
    assert x[cv.penalty][0, 1] == pytest.approx(0.0, abs=1e-6)  # reset at the next step
    # 5.2 m (linearized 4.25 m <= d_check): no visit now, in either direction
    q = 5.2 / math.sqrt(3.0) * np.ones(3)
    _, cq, xq = _solve([np.r_[q, 0.0, 0.0, 0.0]], cps, horizon=1, margin_m=0.5)
    assert cq is not None and not cq.now[0, 0]
    assert round(xq[cq.visit][0, 0, 0]) == 0
    assert xq[cq.penalty][0, 1] == pytest.approx(11.0)


def test_visit_radius_and_penalty_bookkeeping() -> None:
    assert visit_radius_m(5.0, dim=3, n_d=8) == pytest.approx(5.0 * math.sqrt(2.0 / 3.0))
    assert visit_radius_m(5.0, dim=2, n_d=8, margin_m=1.0) == pytest.approx(
        4.0 * math.cos(math.pi / 8))
    with pytest.raises(ValueError):
        visit_radius_m(1.0, dim=3, n_d=8, margin_m=2.0)
    np.testing.assert_allclose(
        advance_penalties([3.0, 4.0], [True, False], growth=[1.0, 2.0]), [0.0, 6.0])
    with pytest.raises(ValueError):
        Checkpoints.make([[0.0, 0.0, 0.0]], [-1.0])
