"""Tests of the MILP modelling layer: model before solve, Big-M helpers, statuses."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from agents.control.milp import INF, Milp


def _range_of(m: Milp, col: int, fixes: dict[int, float]) -> tuple[float, float] | None:
    """Min and max of column ``col`` with some columns fixed; None if infeasible."""
    lb0, ub0 = m.col_lb, m.col_ub
    cost0 = m.cost
    idx = np.array(list(fixes), dtype=np.int64)
    val = np.array(list(fixes.values()), dtype=float)
    m.set_bounds(idx, lb=val, ub=val)
    out = []
    for sense in (1.0, -1.0):
        m._cost[: m.num_cols] = 0.0
        m._cost[col] = sense
        r = m.solve(time_limit_s=5.0, mip_rel_gap=0.0)
        if r.status == "infeasible":
            out = None
            break
        assert r.status == "optimal"
        assert r.x is not None
        out.append(float(r.x[col]))
    m._cost[: m.num_cols] = cost0
    m.set_bounds(np.arange(m.num_cols), lb=lb0, ub=ub0)
    return None if out is None else (out[0], out[1])


# --------------------------------------------------------------- model build
def test_build_counts_bounds_and_matrix() -> None:
    m = Milp()
    x = m.add_vars((2, 3), lb=-1.0, ub=[1.0, 2.0, 3.0], cost=0.5, name="x")
    b = m.add_vars(2, binary=True, lb=-5, ub=7)  # clipped to [0, 1]
    assert x.shape == (2, 3)
    assert x.tolist() == [[0, 1, 2], [3, 4, 5]]
    assert b.tolist() == [6, 7]
    assert m.num_cols == 8 and m.num_integer == 2
    assert m.names["x"] is x
    lo, hi = m.bounds(x)
    np.testing.assert_array_equal(lo, -np.ones((2, 3)))
    np.testing.assert_array_equal(hi, [[1, 2, 3], [1, 2, 3]])
    np.testing.assert_array_equal(m.bounds(b)[0], [0, 0])
    np.testing.assert_array_equal(m.bounds(b)[1], [1, 1])
    rows = m.add_rows([[0, 1], [2, 6]], [[1.0, -2.0], [3.0, 0.0]], lb=[-1, -INF], ub=[1, 4])
    r1 = m.add_row([5, 5, 7], [1.0, 2.0, -1.0], ub=0.0)  # duplicate column summed
    assert rows.tolist() == [0, 1] and r1 == 2
    assert m.num_rows == 3
    a, rlb, rub = m.dense()
    expect = np.zeros((3, 8))
    expect[0, 0], expect[0, 1] = 1, -2
    expect[1, 2] = 3  # the zero coefficient on column 6 is dropped
    expect[2, 5], expect[2, 7] = 3, -1
    np.testing.assert_array_equal(a, expect)
    np.testing.assert_array_equal(rlb, [-1, -INF, -INF])
    np.testing.assert_array_equal(rub, [1, 4, 0])
    start, index, _, _, _ = m.csr()
    assert start.tolist() == [0, 2, 3, 5]
    assert index.size == 5


def test_growth_keeps_earlier_columns() -> None:
    m = Milp()
    a = m.add_vars(200, lb=np.arange(200.0), ub=1000.0)
    m.add_vars(5000, lb=-1.0, ub=1.0)
    np.testing.assert_array_equal(m.bounds(a)[0], np.arange(200.0))


def test_expr_bounds_interval_arithmetic() -> None:
    m = Milp()
    x = m.add_vars(3, lb=[-1.0, 0.0, 2.0], ub=[2.0, 5.0, 3.0])
    lo, hi = m.expr_bounds([x, x], [[1.0, -2.0, 0.5], [0.0, 1.0, -1.0]], [1.0, 0.0])
    # row 0: x0 in [-1,2], -2 x1 in [-10, 0], 0.5 x2 in [1, 1.5], +1
    np.testing.assert_allclose(lo, [-1 - 10 + 1 + 1, 0 - 3])
    np.testing.assert_allclose(hi, [2 + 0 + 1.5 + 1, 5 - 2])
    y = m.add_var(lb=0.0)  # ub = inf
    lo, hi = m.expr_bounds([x[0], y], [1.0, 0.0])
    assert np.isfinite(hi[0])  # zero coefficient on an unbounded column is harmless
    _, hi = m.expr_bounds([x[0], y], [1.0, 1.0])
    assert hi[0] == np.inf
    with pytest.raises(ValueError, match="unbounded"):
        m.add_product(m.add_var(binary=True), [y], [1.0])


def test_hand_checkable_optimum() -> None:
    # max x + 2y s.t. x + y <= 4, x + 3y <= 6, 0 <= x, y; y integer -> (3, 1), 5
    m = Milp()
    x = m.add_var(lb=0.0, ub=10.0, cost=-1.0)
    y = int(m.add_vars(1, lb=0.0, ub=10.0, cost=-2.0, integer=True)[0])
    m.add_rows([[x, y], [x, y]], [[1.0, 1.0], [1.0, 3.0]], ub=[4.0, 6.0])
    r = m.solve(time_limit_s=5.0)
    assert r.status == "optimal" and r.ok
    assert r.x is not None
    np.testing.assert_allclose(r.x, [3.0, 1.0], atol=1e-7)
    assert r.objective == pytest.approx(-5.0)
    assert r.mip_gap <= 1e-4
    assert m.max_violation(r.x) <= 1e-9
    assert m.max_violation([5.0, 1.0]) == pytest.approx(2.0)


# ------------------------------------------------------------------- Big-M
def _x_model() -> tuple[Milp, int, int]:
    m = Milp()
    x = m.add_var(lb=-3.0, ub=5.0)
    d = m.add_var(binary=True)
    return m, x, d


def test_implication_when_1() -> None:
    m, x, d = _x_model()
    m.add_implication(d, [x], [1.0], -1.0)  # d = 1 => x - 1 <= 0
    assert _range_of(m, x, {d: 0}) == pytest.approx((-3.0, 5.0))
    assert _range_of(m, x, {d: 1}) == pytest.approx((-3.0, 1.0))


def test_implication_when_0_and_redundant_rows_skipped() -> None:
    m, x, d = _x_model()
    m.add_implication(d, [x], [1.0], -1.0, when=0)  # d = 0 => x <= 1
    assert _range_of(m, x, {d: 0}) == pytest.approx((-3.0, 1.0))
    assert _range_of(m, x, {d: 1}) == pytest.approx((-3.0, 5.0))
    before = m.num_rows
    rows = m.add_implication(d, [x], [1.0], -9.0)  # x <= 9 always holds: no row
    assert rows.size == 0 and m.num_rows == before


def test_equivalence_2_14e() -> None:
    m, x, d = _x_model()
    eps = 1e-3
    m.add_equivalence(d, [x], [1.0], -1.0, eps=eps)  # d = 1 <=> x <= 1
    assert _range_of(m, x, {d: 1}) == pytest.approx((-3.0, 1.0))
    assert _range_of(m, x, {d: 0}) == pytest.approx((1.0 + eps, 5.0))
    # delta is determined by x: enumerate x values
    for xv, dv in [(-3.0, 1), (0.5, 1), (1.0, 1), (1.5, 0), (5.0, 0)]:
        assert _range_of(m, d, {x: xv}) == pytest.approx((dv, dv))


def test_equivalence_when_0() -> None:
    m, x, d = _x_model()
    m.add_equivalence(d, [x], [1.0], -1.0, eps=1e-3, when=0)  # d = 0 <=> x <= 1
    for xv, dv in [(-2.0, 0), (1.0, 0), (2.0, 1)]:
        assert _range_of(m, d, {x: xv}) == pytest.approx((dv, dv))


def test_reverse_implication_2_14d() -> None:
    m, x, d = _x_model()
    m.add_reverse_implication(d, [x], [1.0], -1.0, eps=1e-3)  # x <= 1 => d = 1
    assert _range_of(m, d, {x: 0.0}) == pytest.approx((1.0, 1.0))
    assert _range_of(m, d, {x: 3.0}) == pytest.approx((0.0, 1.0))


def test_binary_product_2_17() -> None:
    m = Milp()
    d1, d2 = m.add_vars(2, binary=True)
    d3 = int(m.add_and(d1, d2)[0])
    assert m.num_cols == 3 and m.num_rows == 3 and m.num_integer == 3
    for a, b in itertools.product((0, 1), repeat=2):
        assert _range_of(m, d3, {int(d1): a, int(d2): b}) == pytest.approx((a * b, a * b))


def test_binary_product_vectorized() -> None:
    m = Milp()
    d1 = m.add_vars(4, binary=True)
    d2 = m.add_vars(4, binary=True)
    d3 = m.add_and(d1, d2)
    assert d3.shape == (4,) and m.num_rows == 12
    vals = list(itertools.product((0, 1), repeat=2))
    fixes = {int(d1[i]): a for i, (a, _) in enumerate(vals)}
    fixes |= {int(d2[i]): b for i, (_, b) in enumerate(vals)}
    m.set_bounds(list(fixes), lb=list(fixes.values()), ub=list(fixes.values()))
    m.add_cost(d3, -np.ones(4))  # push d3 up: it must still equal the product
    r = m.solve(time_limit_s=5.0)
    assert r.x is not None
    np.testing.assert_allclose(r.x[d3], [a * b for a, b in vals])


def test_continuous_product_2_18() -> None:
    m = Milp()
    x = m.add_var(lb=-1.0, ub=2.0)
    d = m.add_var(binary=True)
    z = int(m.add_product(d, [x], [2.0], 1.0)[0])  # z = d (2x + 1), h in [-1, 5]
    np.testing.assert_allclose([m.bounds(z)[0], m.bounds(z)[1]], [-1.0, 5.0])
    assert m.num_rows == 4
    for xv, dv in itertools.product((-1.0, 0.0, 0.7, 2.0), (0, 1)):
        want = dv * (2 * xv + 1)
        assert _range_of(m, z, {x: xv, d: dv}) == pytest.approx((want, want), abs=1e-9)


def test_abs_and_l1() -> None:
    m = Milp()
    x = m.add_vars(3, lb=[-2.0, 0.0, -4.0], ub=[3.0, 1.0, -1.0])
    t = m.add_l1(x, weight=[1.0, 2.0, 3.0])
    # x1 >= 0 and x2 <= 0 need no auxiliary
    assert t.size == 1
    np.testing.assert_allclose(m.cost[x], [0.0, 2.0, -3.0])
    m.set_bounds(x, lb=[-1.5, 0.5, -2.0], ub=[-1.5, 0.5, -2.0])
    r = m.solve(time_limit_s=5.0)
    assert r.status == "optimal"
    assert r.objective == pytest.approx(1.5 + 1.0 + 6.0)
    m2 = Milp()
    y = m2.add_vars(2, lb=-5.0, ub=5.0)
    t2 = m2.add_abs([y, y], [[1.0, -1.0], [1.0, 1.0]], [1.0, -2.0], weight=1.0)
    m2.set_bounds(y, lb=[2.0, -3.0], ub=[2.0, -3.0])
    r2 = m2.solve(time_limit_s=5.0)
    assert r2.x is not None
    np.testing.assert_allclose(r2.x[t2], [abs(2 + 3 + 1), abs(2 - 3 - 2)])


# ----------------------------------------------------------------- statuses
def test_infeasible_model_reports_infeasible() -> None:
    m = Milp()
    x = m.add_vars(2, binary=True)
    m.add_row(x, [1.0, 1.0], lb=3.0)
    r = m.solve(time_limit_s=5.0)
    assert r.status == "infeasible" and not r.ok
    assert r.x is None and np.isnan(r.objective)


def test_infeasible_lp_reports_infeasible() -> None:
    m = Milp()
    x = m.add_var(lb=0.0, ub=1.0)
    m.add_row([x], [1.0], lb=2.0)
    assert m.solve(time_limit_s=5.0).status == "infeasible"


def test_bad_option_gives_error_status_not_exception() -> None:
    m = Milp()
    m.add_var(lb=0.0, ub=1.0, cost=1.0)
    r = m.solve(options={"no_such_option_xyz": 1})
    assert r.status == "error" and r.x is None


def _knapsack(seed: int = 0, n: int = 80) -> tuple[Milp, np.ndarray]:
    rng = np.random.default_rng(seed)
    m = Milp()
    x = m.add_vars(n, binary=True, cost=-rng.integers(10, 100, n).astype(float))
    w = rng.integers(5, 60, (6, n)).astype(float)
    cap = w.sum(axis=1) / 3
    m.add_rows(np.tile(x, (6, 1)), w, ub=cap)
    start = np.zeros(n)
    for i in np.argsort(m.cost):
        start[i] = 1.0
        if np.any(w @ start > cap):
            start[i] = 0.0
    return m, start


def test_time_limit_with_mip_start_returns_the_start() -> None:
    m, start = _knapsack()
    r = m.solve(time_limit_s=0.0, mip_start=start)
    assert r.status == "feasible"
    assert r.x is not None
    np.testing.assert_allclose(r.x, start)
    assert r.objective == pytest.approx(m.objective_value(start))
    assert r.mip_gap > 0
    r0 = m.solve(time_limit_s=0.0)
    assert r0.status == "no_solution" and r0.x is None


def test_interrupt_predicate_stops_the_mip() -> None:
    m, start = _knapsack(n=200)
    calls = [0]

    def stop() -> bool:
        calls[0] += 1
        return True

    # no wall-clock limit binds: only the predicate stops HiGHS, with the start kept
    r = m.solve(time_limit_s=60.0, mip_rel_gap=0.0, mip_start=start, interrupt=stop)
    assert calls[0] >= 1
    assert r.status == "feasible" and "nterrupt" in r.message
    assert r.objective <= m.objective_value(start) + 1e-9
    never = m.solve(time_limit_s=60.0, mip_rel_gap=1e-2, interrupt=lambda: False)
    assert never.status == "optimal"


def test_infeasible_mip_start_is_ignored() -> None:
    m, start = _knapsack(n=20)
    bad = np.ones_like(start)
    assert m.max_violation(bad) > 0
    r = m.solve(time_limit_s=5.0, mip_start=bad)
    assert r.ok and r.x is not None and m.max_violation(r.x) < 1e-6
    with pytest.raises(ValueError):
        m.add_rows([[0, 99999]], [1.0, 1.0])
    assert m.solve(time_limit_s=1.0, mip_start=np.zeros(3)).status == "error"


def test_partial_start_is_completed() -> None:
    m, start = _knapsack(n=20)
    on = np.flatnonzero(start > 0.5)[:5]
    r = m.solve(time_limit_s=5.0, partial_start=(on, np.ones(on.size)))
    assert r.ok and r.x is not None and m.max_violation(r.x) < 1e-6


def test_relaxation_bounds_the_mip() -> None:
    m, _ = _knapsack(n=20)
    lp = m.solve(time_limit_s=5.0, relax=True)
    mip = m.solve(time_limit_s=5.0)
    assert lp.status == "optimal" and mip.ok
    assert lp.objective <= mip.objective + 1e-9
    assert lp.x is not None
    assert np.any(np.abs(lp.x - np.round(lp.x)) > 1e-6)  # the LP optimum is fractional


def test_no_banner_on_stdout(capfd: pytest.CaptureFixture[str]) -> None:
    import subprocess
    import sys

    code = ("from agents.control.milp import Milp\n"
            "m = Milp(); m.add_var(lb=0.0, ub=1.0, cost=1.0); print(m.solve().status)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == "optimal"
