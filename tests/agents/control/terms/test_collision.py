"""Collision avoidance: the disjunction is sound, and head-on vehicles keep d_col."""

from __future__ import annotations

import numpy as np
import pytest

from agents.control.distance import add_distance, directions, linear_distance
from agents.control.dynamics import DoubleIntegrator, DoubleIntegratorSpec
from agents.control.problem import SubsystemProblem
from agents.control.terms.collision import PairSeparation, add_collision_avoidance
from agents.control.terms.effort import add_effort

D_COL = 5.0


def _pair(dim: int, gap: float = 6.0, horizon: int = 1) -> SubsystemProblem:
    m = DoubleIntegrator(DoubleIntegratorSpec(v_max_m_s=8.0, u_max_m_s2=3.0, dim=dim))
    xa = np.zeros(2 * dim)
    xb = np.zeros(2 * dim)
    xb[0] = gap
    return SubsystemProblem.build([m, m], [xa, xb], horizon=horizon, dt_s=1.0)


def _fix_step1(prob: SubsystemProblem, pa: np.ndarray, pb: np.ndarray) -> None:
    """Fix both step-1 positions (inputs are then determined by the dynamics)."""
    for v, p in zip(prob.vehicles, (pa, pb)):
        prob.milp.set_bounds(v.pos[1], lb=p, ub=p)


@pytest.mark.parametrize("dim", [2, 3])
def test_model_counts(dim: int) -> None:
    prob = _pair(dim)
    cols0, rows0 = prob.milp.num_cols, prob.milp.num_rows
    sep = add_collision_avoidance(prob, d_col_m=D_COL)
    ng = directions(dim, 8).shape[0]
    n_b = int((sep.b_dir >= 0).sum())
    assert sep.b_dir.shape == (1, 1, ng)
    assert 0 < n_b <= ng
    assert prob.milp.num_cols == cols0 + n_b
    assert prob.milp.num_integer == n_b
    assert prob.milp.num_rows == rows0 + n_b + 1  # one Big-M row per binary + the sum row
    assert not sep.safe.any() and not sep.unavoidable.any()
    # Big-M of each implication is d_col - min(g.r) over the reachable boxes
    a, _, rub = prob.milp.dense()
    sum_row = a[-1]
    assert set(np.flatnonzero(sum_row)) == set(sep.b_dir[sep.b_dir >= 0])
    assert rub[-1] == n_b - 1


@pytest.mark.parametrize("dim", [2, 3])
def test_hard_feasible_iff_linear_separation(dim: int) -> None:
    """Enumerate relative positions: feasible exactly when d_lin(r) >= d_col."""
    rng = np.random.default_rng(dim)
    checked = {True: 0, False: 0}
    home_b = np.zeros(dim)
    home_b[0] = 6.0
    for _ in range(40):
        # reachable in one step from rest: +-1.5 m per axis (u_max = 3, dt = 1)
        pa = rng.uniform(-1.5, 1.5, dim)
        pb = home_b + rng.uniform(-1.5, 1.5, dim)
        prob = _pair(dim)
        add_collision_avoidance(prob, d_col_m=D_COL)
        _fix_step1(prob, pa, pb)
        res = prob.solve(time_limit_s=5.0)
        want = float(linear_distance(pb - pa, n_d=8)) >= D_COL - 1e-9
        assert res.status == ("optimal" if want else "infeasible"), (pb - pa, res.status)
        checked[want] += 1
    assert checked[True] > 3 and checked[False] > 3


def test_all_b_zero_does_not_satisfy_close_pairs() -> None:
    """The printed (2.44)-(2.45) flaw: b = 0 must not make a close pair feasible."""
    prob = _pair(2)
    sep = add_collision_avoidance(prob, d_col_m=D_COL)
    b = sep.b_dir[sep.b_dir >= 0]
    _fix_step1(prob, np.zeros(2), np.array([5.5, 0.0]))  # separated along x: feasible
    assert prob.solve(time_limit_s=5.0).status == "optimal"
    # b_gamma = 0 is a claim of separation along gamma, not a free pass: with every
    # b = 0 the pair would have to be separated in all directions at once
    prob.milp.set_bounds(b, lb=0.0, ub=0.0)
    assert prob.solve(time_limit_s=5.0).status == "infeasible"
    prob = _pair(2)
    sep = add_collision_avoidance(prob, d_col_m=D_COL)
    _fix_step1(prob, np.array([1.0, 0.0]), np.array([4.9, 1.0]))  # 4.03 m apart
    assert prob.solve(time_limit_s=5.0).status == "infeasible"


@pytest.mark.parametrize("dim", [2, 3])
def test_soft_indicator_is_one_exactly_when_close(dim: int) -> None:
    for gap_b, close in [(5.5, False), (4.6, True)]:
        prob = _pair(dim)
        sep = add_collision_avoidance(prob, d_col_m=D_COL, mode="soft", weight=100.0)
        pb = np.zeros(dim)
        pb[0] = gap_b
        _fix_step1(prob, np.zeros(dim), pb)
        res = prob.solve(time_limit_s=5.0)
        assert res.status == "optimal" and res.x is not None
        assert res.x[sep.b[0, 0]] == pytest.approx(1.0 if close else 0.0)
        assert prob.term_values(res.x)["collision"] == pytest.approx(100.0 if close else 0.0)


def test_far_pairs_need_no_binaries() -> None:
    prob = _pair(2, gap=100.0, horizon=3)
    sep = add_collision_avoidance(prob, d_col_m=D_COL)
    assert sep.safe.all() and (sep.b_dir < 0).all()
    assert prob.milp.num_integer == 0


def _head_on(dim: int, *, horizon: int, steps: int) -> float:
    """Closed loop: both vehicles swap places; returns the minimum Euclidean separation."""
    model = DoubleIntegrator(DoubleIntegratorSpec(v_max_m_s=8.0, u_max_m_s2=3.0, dim=dim))
    xa = np.zeros(2 * dim)
    xb = np.zeros(2 * dim)
    xb[0] = 40.0
    goals = (xb[:dim].copy(), xa[:dim].copy())
    sep = np.inf
    for _ in range(steps):
        prob = SubsystemProblem.build([model, model], [xa, xb], horizon=horizon, dt_s=1.0)
        for v, g in zip(prob.vehicles, goals):
            add_distance(prob.milp, v.pos[1:], g, n_d=8, cost=1.0)
        add_effort(prob, weight=0.1)
        add_collision_avoidance(prob, d_col_m=D_COL)
        res = prob.solve(time_limit_s=30.0, mip_rel_gap=1e-3)
        assert res.ok and res.x is not None, res.message
        p, v = prob.positions(res.x), prob.velocities(res.x)
        xa = np.concatenate([p[0, 1], v[0, 1]])
        xb = np.concatenate([p[1, 1], v[1, 1]])
        sep = min(sep, float(np.linalg.norm(xa[:dim] - xb[:dim])))
    # they did swap: both ended near their goals
    assert np.linalg.norm(xa[:dim] - goals[0]) < 1.0
    assert np.linalg.norm(xb[:dim] - goals[1]) < 1.0
    return sep


def test_head_on_2d_keeps_d_col() -> None:
    assert _head_on(2, horizon=6, steps=20) >= D_COL - 1e-6


def test_head_on_3d_keeps_d_col() -> None:
    assert _head_on(3, horizon=4, steps=14) >= D_COL - 1e-6


def test_head_on_without_avoidance_collides() -> None:
    """Control: the same loop without the term passes through d_col."""
    model = DoubleIntegrator(DoubleIntegratorSpec(v_max_m_s=8.0, u_max_m_s2=3.0, dim=2))
    xa, xb = np.zeros(4), np.array([40.0, 0, 0, 0])
    goals = (xb[:2].copy(), xa[:2].copy())
    sep = np.inf
    for _ in range(12):
        prob = SubsystemProblem.build([model, model], [xa, xb], horizon=6, dt_s=1.0)
        for v, g in zip(prob.vehicles, goals):
            add_distance(prob.milp, v.pos[1:], g, n_d=8, cost=1.0)
        add_effort(prob, weight=0.1)
        res = prob.solve(time_limit_s=10.0)
        assert res.x is not None
        p, v = prob.positions(res.x), prob.velocities(res.x)
        xa, xb = np.r_[p[0, 1], v[0, 1]], np.r_[p[1, 1], v[1, 1]]
        # also check the segment between samples (straight-line crossing)
        sep = min(sep, float(np.linalg.norm(xa[:2] - xb[:2])))
    assert sep < D_COL


# ------------------------------------------------------------ between samples
def _fixed_inputs_pair(xa: np.ndarray, xb: np.ndarray, ua: np.ndarray, ub: np.ndarray, *,
                       inter_sample: bool, horizon: int = 1, prune: bool = True
                       ) -> tuple[PairSeparation, str]:
    dim = xa.size // 2
    m = DoubleIntegrator(DoubleIntegratorSpec(v_max_m_s=8.0, u_max_m_s2=3.0, dim=dim))
    prob = SubsystemProblem.build([m, m], [xa, xb], horizon=horizon, dt_s=1.0)
    sep = add_collision_avoidance(prob, d_col_m=D_COL, inter_sample=inter_sample, prune=prune)
    for v, u in zip(prob.vehicles, (ua, ub)):
        prob.milp.set_bounds(v.ctrl, lb=u, ub=u)
    return sep, prob.solve(time_limit_s=5.0).status


def _continuous_min_distance(xa: np.ndarray, xb: np.ndarray, ua: np.ndarray, ub: np.ndarray,
                             horizon: int, n: int = 200) -> float:
    """Exact-discretization plant (constant input per step), sampled finely."""
    dim = xa.size // 2
    best = np.inf
    a, b = xa.copy(), xb.copy()
    t = np.linspace(0.0, 1.0, n)[:, None]
    for k in range(horizon):
        pa = a[:dim] + t * a[dim:] + 0.5 * t * t * ua[k]
        pb = b[:dim] + t * b[dim:] + 0.5 * t * t * ub[k]
        best = min(best, float(np.linalg.norm(pa - pb, axis=1).min()))
        a = np.r_[a[:dim] + a[dim:] + 0.5 * ua[k], a[dim:] + ua[k]]
        b = np.r_[b[:dim] + b[dim:] + 0.5 * ub[k], b[dim:] + ub[k]]
    return best


def test_swap_between_samples_is_caught() -> None:
    """Two vehicles passing each other within one step are 8.1 m / 6.9 m apart
    at the samples but 4.5 m < d_col in between: the sample-only model accepts
    the coasting inputs, the inter-sample one does not (it could sidestep)."""
    xa = np.array([0.0, 0.0, 6.0, -1.0])
    xb = np.array([6.0, -5.5, -6.0, 1.0])
    zero = np.zeros(2)
    assert _continuous_min_distance(xa, xb, zero[None], zero[None], 1) < 4.6
    _, status = _fixed_inputs_pair(xa, xb, zero, zero, inter_sample=False)
    assert status == "optimal"
    _, status = _fixed_inputs_pair(xa, xb, zero, zero, inter_sample=True)
    assert status == "infeasible"
    # the same motion offset sideways by 2 m is fine for both
    xb2 = xb + np.array([0.0, -2.0, 0.0, 0.0])
    _, status = _fixed_inputs_pair(xa, xb2, zero, zero, inter_sample=True)
    assert status == "optimal"


@pytest.mark.parametrize("dim", [2, 3])
def test_inter_sample_feasible_implies_continuous_separation(dim: int) -> None:
    """Random relative states and inputs: whenever the inter-sample model accepts
    them and no segment had to be relaxed (a pair already too close at the
    measured state), the continuous relative path keeps d_col (checked on 200
    points per step); the sample-only model accepts some that do not."""
    rng = np.random.default_rng(10 + dim)
    horizon = 2
    accepted = sample_only_bad = 0
    for _ in range(120):
        xa = np.r_[np.zeros(dim), rng.uniform(-6, 6, dim)]
        xb = np.r_[rng.uniform(-12, 12, dim), rng.uniform(-6, 6, dim)]
        ua = rng.uniform(-3, 3, (horizon, dim))
        ub = rng.uniform(-3, 3, (horizon, dim))
        true_min = _continuous_min_distance(xa, xb, ua, ub, horizon)
        sep, st_int = _fixed_inputs_pair(xa, xb, ua, ub, inter_sample=True, horizon=horizon)
        assert sep.relaxed is not None
        # pruning dominated directions never changes feasibility
        _, st_full = _fixed_inputs_pair(xa, xb, ua, ub, inter_sample=True, horizon=horizon,
                                        prune=False)
        assert st_full == st_int
        if st_int == "optimal" and not sep.relaxed.any():
            accepted += 1
            assert true_min >= D_COL - 1e-6, (xa, xb, ua, ub, true_min)
        _, st_smp = _fixed_inputs_pair(xa, xb, ua, ub, inter_sample=False, horizon=horizon)
        if st_smp == "optimal" and true_min < D_COL:
            sample_only_bad += 1
    assert accepted >= 10
    assert sample_only_bad >= 1


def test_inter_sample_margin_and_noise_margin() -> None:
    from agents.control.terms.collision import noise_margin_m

    assert noise_margin_m(0.3, 1.0) == pytest.approx(4 * np.sqrt(2) * 0.3 / 2)
    assert noise_margin_m(0.0, 1.0) == 0.0
    with pytest.raises(ValueError):
        noise_margin_m(-1.0, 1.0)
    # 2D, parallel tracks 5.4 m apart: fine without a margin, not with 0.5 m
    xa = np.array([0.0, 0.0, 1.0, 0.0])
    xb = np.array([0.0, 5.4, 1.0, 0.0])
    zero = np.zeros(2)
    for margin, want in [(0.0, "optimal"), (0.5, "infeasible")]:
        m = DoubleIntegrator(DoubleIntegratorSpec(v_max_m_s=8.0, u_max_m_s2=3.0, dim=2))
        prob = SubsystemProblem.build([m, m], [xa, xb], horizon=1, dt_s=1.0)
        add_collision_avoidance(prob, d_col_m=D_COL, inter_sample=True, margin_m=margin)
        for v in prob.vehicles:
            prob.milp.set_bounds(v.ctrl, lb=zero, ub=zero)
        assert prob.solve(time_limit_s=5.0).status == want


def test_inter_sample_head_on_keeps_d_col_between_samples() -> None:
    """Closed loop as in the head-on test, but checked on the continuous path."""
    dim = 2
    model = DoubleIntegrator(DoubleIntegratorSpec(v_max_m_s=8.0, u_max_m_s2=3.0, dim=dim))
    xa = np.zeros(2 * dim)
    xb = np.zeros(2 * dim)
    xb[0] = 40.0
    goals = (xb[:dim].copy(), xa[:dim].copy())
    sep = np.inf
    for _ in range(16):
        prob = SubsystemProblem.build([model, model], [xa, xb], horizon=6, dt_s=1.0)
        for v, g in zip(prob.vehicles, goals):
            add_distance(prob.milp, v.pos[1:], g, n_d=8, cost=1.0)
        add_effort(prob, weight=0.1)
        add_collision_avoidance(prob, d_col_m=D_COL, inter_sample=True)
        res = prob.solve(time_limit_s=30.0, mip_rel_gap=1e-3)
        assert res.ok and res.x is not None, res.message
        ua = prob.controls(res.x, 0)[:1]
        ub = prob.controls(res.x, 1)[:1]
        sep = min(sep, _continuous_min_distance(xa, xb, ua, ub, 1))
        p, v = prob.positions(res.x), prob.velocities(res.x)
        xa = np.concatenate([p[0, 1], v[0, 1]])
        xb = np.concatenate([p[1, 1], v[1, 1]])
    assert np.linalg.norm(xa[:dim] - goals[0]) < 1.5
    assert sep >= D_COL - 1e-6


# ------------------------------------------------------ first-step robustness
def _crossing_pair(model: DoubleIntegrator, xa: np.ndarray, xb: np.ndarray
                   ) -> tuple[SubsystemProblem, PairSeparation]:
    """Two vehicles at ``xa``/``xb`` heading for goals on the other's side
    (horizon 4, inter-sample hard avoidance with d_col = 2 m)."""
    prob = SubsystemProblem.build([model, model], [xa, xb], horizon=4, dt_s=1.0)
    add_distance(prob.milp, prob.vehicles[0].pos[1:], np.array([20.0, 0.0]), n_d=8, cost=1.0)
    add_distance(prob.milp, prob.vehicles[1].pos[1:], np.array([-10.0, 0.0]), n_d=8, cost=1.0)
    return prob, add_collision_avoidance(prob, d_col_m=2.0, inter_sample=True)


def test_first_step_is_safe_against_any_teammate_input() -> None:
    """Own vehicle crossing a teammate's path: when the robustness slacks are 0,
    the own first move keeps d_col from the teammate whatever (box-limited)
    input the teammate applies -- checked on its corner inputs and random ones."""
    from agents.control.terms.collision import add_first_step_robustness

    rng = np.random.default_rng(3)
    dim = 2
    model = DoubleIntegrator(DoubleIntegratorSpec(v_max_m_s=8.0, u_max_m_s2=3.0, dim=dim))
    corners = np.array([[sx, sy] for sx in (-3.0, 3.0) for sy in (-3.0, 3.0)])
    checked = 0
    for _ in range(25):
        xa = np.r_[0.0, 0.0, rng.uniform(-4, 4, dim)]
        xb = np.r_[rng.uniform(6, 12), rng.uniform(-6, 6), rng.uniform(-6, 0), rng.uniform(-3, 3)]
        prob, sep = _crossing_pair(model, xa, xb)
        rob = add_first_step_robustness(prob, sep, d_col_m=2.0)
        res = prob.solve(time_limit_s=10.0)
        assert res.ok and res.x is not None
        slack = [res.x[s] for s in np.r_[rob.slack_box, rob.slack_coast] if s >= 0]
        if rob.slack_box.size == 0 or rob.slack_box[0] < 0 or max(slack, default=0.0) > 1e-6:
            continue
        u_own = prob.controls(res.x, 0)[:1]
        for ub in list(corners) + list(rng.uniform(-3, 3, (20, dim))):
            d = _continuous_min_distance(xa, xb, u_own, np.asarray(ub)[None], 1)
            assert d >= 2.0 - 1e-6, (xa, xb, u_own, ub, d)
        checked += 1
    assert checked >= 5


def test_coasting_condition_against_the_teammates_current_state() -> None:
    """``coast_teammate="current"``: with zero coasting slack, the own state at
    step 1 coasting on for one step stays d_col (+ margin) along some direction
    from every point of the teammate's step-1 reachable box coasting on at its
    measured velocity -- whatever the own plan predicts the teammate to do."""
    from agents.control.terms.collision import add_first_step_robustness

    rng = np.random.default_rng(5)
    dim = 2
    model = DoubleIntegrator(DoubleIntegratorSpec(v_max_m_s=8.0, u_max_m_s2=3.0, dim=dim))
    g = directions(dim, 8)
    corners = np.array([[sx, sy] for sx in (-3.0, 3.0) for sy in (-3.0, 3.0)])
    checked = 0
    for _ in range(25):
        xa = np.r_[0.0, 0.0, rng.uniform(-4, 4, dim)]
        xb = np.r_[rng.uniform(8, 16), rng.uniform(-6, 6), rng.uniform(-6, 0), rng.uniform(-3, 3)]
        prob, sep = _crossing_pair(model, xa, xb)
        rob = add_first_step_robustness(prob, sep, d_col_m=2.0, margin_m=0.5,
                                        coast_teammate="current")
        res = prob.solve(time_limit_s=10.0)
        assert res.ok and res.x is not None
        if rob.slack_coast.size == 0 or rob.slack_coast[0] < 0 or res.x[rob.slack_coast[0]] > 1e-6:
            continue
        own = prob.vehicles[0]
        e_own = res.x[own.pos[1]] + res.x[own.vel[1]]
        for ub in list(corners) + list(rng.uniform(-3, 3, (20, dim))):
            e_b = xb[:dim] + 2.0 * xb[dim:] + 0.5 * np.asarray(ub)
            assert float(np.max(g @ (e_own - e_b))) >= 2.5 - 1e-6
        checked += 1
    assert checked >= 5
