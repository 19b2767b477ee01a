"""Primal heuristic of the patrol MILP: reachability, exact penalty terms, assignment."""

from __future__ import annotations

import numpy as np
import pytest

from agents.control.dynamics import reachable_bounds
from agents.control.heuristic import (
    UNREACHABLE,
    Lookahead,
    VisitOptions,
    checkpoint_cost,
    earliest_arrivals,
    leg_steps,
    penalty_rollout,
    penalty_scale,
    plan_visits,
    ranked_visit_plans,
    tail_cost,
    visit_options,
)


def _boxes(starts):
    lo, hi = [], []
    for p in starts:
        pl, ph, _, _ = reachable_bounds(np.r_[p, 0, 0, 0], horizon=10, dt_s=1.0,
                                        v_max=np.full(3, 8.0), u_max=np.full(3, 3.0))
        lo.append(pl)
        hi.append(ph)
    return np.stack(lo), np.stack(hi)


def test_earliest_arrival_matches_bang_bang_distance() -> None:
    lo, hi = _boxes([(0.0, 0.0, 0.0)])
    # from rest, 3 m/s^2 capped at 8 m/s (exact discretization): 1.5, 6, 13, 21, ... m
    targets = np.array([[0.0, 0.0, 0.0], [6.0 + 4.0, 0, 0], [13.0 + 4.0, 0, 0], [500.0, 0, 0]])
    arr = earliest_arrivals(lo, hi, targets, 4.0)
    np.testing.assert_array_equal(arr[0, :3], [0, 2, 3])
    assert arr[0, 3] == UNREACHABLE


def test_penalty_rollout_and_cost_by_hand() -> None:
    vis = np.zeros((2, 4), dtype=bool)
    vis[0, 1] = True  # checkpoint 0 visited at k = 1
    p = penalty_rollout([5.0, 2.0], [1.0, 2.0], vis)
    np.testing.assert_allclose(p, [[5, 6, 0, 1], [2, 4, 6, 8]])
    scale = penalty_scale([5.0, 2.0], [1.0, 2.0])
    assert scale == 5.0
    # J3: sum of h = s p = (5 + 0 + 0 + 1) + (2 + 4 + 6 + 8) = 26 over n_C p_max^0 = 10
    # J4: N / p_max^0 * max p = 3 / 5 * 8
    cost = checkpoint_cost(p, vis, q3=1.0, q4=1.0, p_scale=scale)
    assert cost == pytest.approx(26 / 10 + 3 / 5 * 8)
    assert penalty_scale([0.0, 0.0], [0.5, 2.0]) == 2.0


def test_single_vehicle_prefers_high_penalty_checkpoint() -> None:
    lo, hi = _boxes([(0.0, 0.0, 0.0)])
    targets = np.array([[15.0, 0, 0], [-15.0, 0, 0]])
    arr = earliest_arrivals(lo, hi, targets, 4.0)
    assert arr[0, 0] == arr[0, 1]
    plan = plan_visits(arr, [1.0, 30.0], np.ones(2), horizon=10, q3=2000, q4=2000)
    assert plan.visits[0][0][0] == 1


def test_two_vehicles_split_the_checkpoints() -> None:
    lo, hi = _boxes([(0.0, 0.0, 0.0), (1.0, 0.0, 0.0)])
    targets = np.array([[20.0, 0, 0], [-20.0, 0, 0]])
    arr = earliest_arrivals(lo, hi, targets, 4.0)
    plan = plan_visits(arr, [10.0, 10.0], np.ones(2), horizon=10, q3=2000, q4=2000)
    firsts = {seq[0][0] for seq in plan.visits if seq}
    assert firsts == {0, 1}
    # coordinate descent (forced by a tiny combination limit) finds the same split
    plan2 = plan_visits(arr, [10.0, 10.0], np.ones(2), horizon=10, q3=2000, q4=2000,
                        max_combinations=1)
    assert {seq[0][0] for seq in plan2.visits if seq} == {0, 1}


def test_ranked_plans_are_sorted_and_the_first_is_the_best() -> None:
    lo, hi = _boxes([(0.0, 0.0, 0.0), (1.0, 0.0, 0.0)])
    targets = np.array([[20.0, 0, 0], [-20.0, 0, 0]])
    arr = earliest_arrivals(lo, hi, targets, 4.0)
    ranked = ranked_visit_plans(arr, [10.0, 10.0], np.ones(2), horizon=10, q3=2000,
                                q4=2000, n_best=4)
    assert len(ranked) == 4
    costs = [p.cost for p in ranked]
    assert costs == sorted(costs)
    best = plan_visits(arr, [10.0, 10.0], np.ones(2), horizon=10, q3=2000, q4=2000)
    assert ranked[0].visits == best.visits and ranked[0].cost == best.cost
    assert len({p.visits for p in ranked}) == 4  # distinct combinations
    # the exact J3 + J4 of every returned plan is its cost (no separable term)
    for p in ranked:
        pen = penalty_rollout([10.0, 10.0], np.ones(2), p.visited)
        assert np.isclose(checkpoint_cost(pen, p.visited, q3=2000, q4=2000,
                                          p_scale=penalty_scale([10.0, 10.0], np.ones(2))),
                          p.cost)
    with pytest.raises(ValueError, match="n_best"):
        ranked_visit_plans(arr, [10.0, 10.0], np.ones(2), horizon=10, q3=2000, q4=2000,
                           n_best=0)


def test_visit_options_second_leg_timing() -> None:
    arr = np.array([[2, UNREACHABLE]])
    targets = np.array([[0.0, 0, 0], [16.0, 0, 0]])
    opts = visit_options(arr, targets, horizon=10, second=True, speed_m_s=np.array([8.0]),
                         dt_s=1.0)[0]
    assert () in opts and ((0, 2),) in opts
    assert ((0, 2), (1, 5)) in opts  # 2 + 1 slack + ceil(16 / 8)


def test_leg_steps_use_the_longest_axis() -> None:
    targets = np.array([[0.0, 0, 0], [40.0, 0, 0], [30.0, 30.0, 10.0]])
    legs = leg_steps(targets, 8.0, 1.0)
    # 40 m along x: 5 steps; (30, 30, 10): per-axis limits, 30 m -> 4 steps;
    # (-10, 30, 10) between the last two: 4 steps
    np.testing.assert_array_equal(legs, [[0, 5, 4], [5, 0, 4], [4, 4, 0]])
    assert leg_steps(np.array([[0.0, 0, 0], [0.5, 0, 0]]), 8.0, 1.0)[0, 1] == 1  # >= 1


def test_tail_cost_by_hand() -> None:
    # one vehicle visits checkpoint 0 at step 1 of a 2-step horizon; legs of 3 steps;
    # 4 steps beyond the horizon: it goes on to checkpoint 1 at step 4, and the
    # way back (step 7) is beyond the window
    vis = np.zeros((1, 2, 3), dtype=bool)
    vis[0, 0, 1] = True
    la = Lookahead(np.array([[[0, 3], [3, 0]]]), steps=4)
    cost = tail_cost([0.0, 0.0], [1.0, 1.0], vis, np.array([[0]]), np.array([[1]]),
                     np.array([[1, UNREACHABLE]]), la, q3=1.0, q4=1.0, p_scale=1.0)
    # k = 3..6: p_0 = 1, 2, 3, 4; p_1 = 3, 4 (visited: h = 0), 0, 1
    # J3 part: (10 + 4) / (n_C = 2); per-step max: 3 + 4 + 3 + 4
    assert cost[0] == pytest.approx(14 / 2 + 14)
    # a vehicle without a planned visit starts from its earliest arrivals, and
    # one that reaches nothing within the horizon is left out (penalties just grow)
    none = np.zeros((2, 2, 3), dtype=bool)
    c2 = tail_cost([0.0, 0.0], [1.0, 1.0], none, np.array([[-1], [-1]]), np.array([[0], [0]]),
                   np.array([[2, UNREACHABLE]]), la, q3=1.0, q4=1.0, p_scale=1.0)
    assert c2[0] == c2[1]
    c3 = tail_cost([0.0, 0.0], [1.0, 1.0], none[:1], np.array([[-1]]), np.array([[0]]),
                   np.array([[UNREACHABLE, UNREACHABLE]]), la, q3=1.0, q4=1.0, p_scale=1.0)
    # nobody visits: p = 3..6 for both checkpoints
    assert c3[0] == pytest.approx(2 * 18 / 2 + 18)
    assert c2[0] < c3[0]  # the vehicle's visit at step 2 resets checkpoint 0


def test_lookahead_breaks_a_horizon_tie_towards_the_cluster() -> None:
    # horizon 1: checkpoints 0 and 1 (same penalty) are both reachable at step 1,
    # checkpoint 2 only later; 2 is one step from 1 and ten from 0. Within the
    # horizon both choices cost the same (enumeration order picks 0); the
    # look-ahead sees that after 1 the vehicle reaches 2 at step 2
    arr = np.array([[1, 1, UNREACHABLE]])
    p0, g = [10.0, 10.0, 10.0], np.ones(3)
    myopic = plan_visits(arr, p0, g, horizon=1, q3=2000, q4=2000)
    assert myopic.visits == (((0, 1),),)
    legs = np.array([[[0, 10, 10], [10, 0, 1], [10, 1, 0]]])
    ahead = plan_visits(arr, p0, g, horizon=1, q3=2000, q4=2000,
                        lookahead=Lookahead(legs, steps=12))
    assert ahead.visits == (((1, 1),),)
    # the options of visit_options carry the legs and switch the look-ahead on
    opts = visit_options(arr, np.array([[0.0, 0, 0], [80.0, 0, 0], [80.0, 8.0, 0]]), horizon=1,
                         second=False, speed_m_s=np.array([8.0]), dt_s=1.0, lookahead_steps=12)
    assert isinstance(opts[0], VisitOptions) and opts[0].legs is not None
    np.testing.assert_array_equal(opts[0].legs, legs[0])
    assert plan_visits(arr, p0, g, horizon=1, q3=2000, q4=2000,
                       options=opts).visits == (((1, 1),),)


def test_a_vehicle_inside_the_radius_now_visits_in_every_plan() -> None:
    # arrival 0 = the vehicle is at checkpoint 0 now: a fact, not a choice, so
    # every ranked plan counts it, and the best plan goes on to checkpoint 1
    arr = np.array([[0, 3]])
    ranked = ranked_visit_plans(arr, [10.0, 8.0], np.ones(2), horizon=4, q3=2000, q4=2000,
                                n_best=3)
    for plan in ranked:
        assert plan.visited[0, 0]
        np.testing.assert_allclose(penalty_rollout([10.0, 8.0], np.ones(2), plan.visited)[0, 1],
                                   0.0)
    assert ranked[0].visits[0][-1] == (1, 3)


def test_lookahead_candidates_share_the_best_plans_first_checkpoints() -> None:
    # two vehicles, three checkpoints; every returned candidate sends each
    # vehicle to the same first checkpoint as the best plan (the MILP's own
    # objective later only chooses among timings and second visits)
    lo, hi = _boxes([(0.0, 0.0, 0.0), (1.0, 0.0, 0.0)])
    targets = np.array([[12.0, 0, 0], [-12.0, 0, 0], [0.0, 14.0, 0]])
    arr = earliest_arrivals(lo, hi, targets, 4.0)
    opts = visit_options(arr, targets, horizon=10, second=True, speed_m_s=np.full(2, 6.4),
                         dt_s=1.0, lookahead_steps=20)
    ranked = ranked_visit_plans(arr, [10.0, 12.0, 8.0], np.ones(3), horizon=10, q3=2000,
                                q4=2000, options=opts, n_best=6)
    assert len(ranked) > 1
    first = [seq[0][0] if seq else -1 for seq in ranked[0].visits]
    assert all([seq[0][0] if seq else -1 for seq in p.visits] == first for p in ranked)
    assert [p.cost for p in ranked] == sorted(p.cost for p in ranked)
    # without the look-ahead the ranking mixes first checkpoints
    plain = ranked_visit_plans(arr, [10.0, 12.0, 8.0], np.ones(3), horizon=10, q3=2000,
                               q4=2000, options=[list(o) for o in opts], n_best=6)
    assert len({tuple(seq[0][0] if seq else -1 for seq in p.visits) for p in plain}) > 1
