"""Tests of the distance linearization (2.32)/(2.33) and the work area (2.34)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from agents.control.distance import (
    add_distance,
    add_point_distances,
    conservative_radius,
    directions,
    dominated_directions,
    in_work_area,
    linear_distance,
    lower_factor,
    work_area_rows,
)
from agents.control.milp import Milp

coord = st.floats(min_value=-1e3, max_value=1e3, allow_nan=False, allow_infinity=False)
n_ds = st.integers(min_value=3, max_value=24)


def test_thesis_example_fig_2_5() -> None:
    # (6, 7) vs (4, 4), n_d = 8: Euclidean 3.6056, linearized 3.5355
    assert linear_distance(np.array([2.0, 3.0]), n_d=8) == pytest.approx(3.5355, abs=1e-4)


def test_direction_counts() -> None:
    assert directions(2, 8).shape == (8, 2)
    assert directions(3, 8).shape == (18, 3)  # 24 minus 6 shared axis directions
    assert directions(3, 6).shape == (16, 3)  # only +-z is shared
    np.testing.assert_allclose(np.linalg.norm(directions(3, 8), axis=1), 1.0)


@settings(max_examples=200, deadline=None)
@given(x=coord, y=coord, n_d=n_ds)
def test_2d_bounds(x: float, y: float, n_d: int) -> None:
    r = np.array([x, y])
    e = float(np.hypot(x, y))
    d = float(linear_distance(r, n_d=n_d))
    assert d <= e + 1e-9
    assert d >= math.cos(math.pi / n_d) * e - 1e-9


@settings(max_examples=200, deadline=None)
@given(x=coord, y=coord, z=coord, n_d=st.sampled_from([4, 6, 8, 12, 16]))
def test_3d_bounds(x: float, y: float, z: float, n_d: int) -> None:
    r = np.array([x, y, z])
    e = float(np.linalg.norm(r))
    d = float(linear_distance(r, n_d=n_d))
    assert d <= e + 1e-9
    assert d >= lower_factor(3, n_d) * e - 1e-9


def test_3d_factor_values_and_attained() -> None:
    assert lower_factor(2, 8) == pytest.approx(math.cos(math.pi / 8))
    assert lower_factor(3, 8) == pytest.approx(math.sqrt(2 / 3), abs=1e-9)
    assert lower_factor(3, 4) == pytest.approx(1 / math.sqrt(3), abs=1e-9)
    # attained along the space diagonal for n_d = 8
    u = np.ones(3) / math.sqrt(3)
    assert linear_distance(u, n_d=8) == pytest.approx(lower_factor(3, 8))
    # worse than the 2D factor, and no random direction beats it
    rng = np.random.default_rng(0)
    v = rng.normal(size=(20000, 3))
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    assert linear_distance(v, n_d=8).min() >= lower_factor(3, 8) - 1e-12
    assert conservative_radius(5.0, dim=3, n_d=8) == pytest.approx(5.0 * math.sqrt(2 / 3))


@pytest.mark.parametrize("dim", [2, 3])
def test_milp_distance_equals_linear_distance(dim: int) -> None:
    rng = np.random.default_rng(dim)
    m = Milp()
    p = m.add_vars((4, dim), lb=-50.0, ub=50.0)
    t = rng.uniform(-10, 10, dim)
    d = add_distance(m, p, t, n_d=8, cost=1.0)
    nd = directions(dim, 8).shape[0]
    assert d.shape == (4,)
    assert m.num_rows == 4 * nd and m.num_cols == 4 * dim + 4
    lo, hi = m.bounds(d)
    assert np.all(lo >= 0) and np.all(np.isfinite(hi))
    pv = rng.uniform(-40, 40, (4, dim))
    m.set_bounds(p, lb=pv, ub=pv)
    r = m.solve(time_limit_s=5.0)
    assert r.status == "optimal" and r.x is not None
    np.testing.assert_allclose(r.x[d], linear_distance(pv - t, n_d=8), atol=1e-7)


def test_milp_distance_between_vehicles() -> None:
    m = Milp()
    p = m.add_vars((2, 3), lb=-50.0, ub=50.0)
    q = m.add_vars((2, 3), lb=-50.0, ub=50.0)
    d = add_distance(m, p, np.zeros(3), other=q, n_d=8, cost=1.0)
    pv = np.array([[1.0, 2.0, 3.0], [10.0, -4.0, 0.0]])
    qv = np.array([[0.0, 0.0, 0.0], [-3.0, 1.0, 2.0]])
    m.set_bounds(p, lb=pv, ub=pv)
    m.set_bounds(q, lb=qv, ub=qv)
    r = m.solve(time_limit_s=5.0)
    assert r.x is not None
    np.testing.assert_allclose(r.x[d], linear_distance(pv - qv, n_d=8), atol=1e-7)


def test_work_area_polygon() -> None:
    m = Milp()
    p = m.add_vars((1, 2), lb=-100.0, ub=100.0, cost=[-1.0, 0.0])  # push x to the boundary
    rows = work_area_rows(m, p, radius_m=10.0, n_d=8, center=(2.0, 0.0))
    assert rows.size == 8
    r = m.solve(time_limit_s=5.0)
    assert r.x is not None
    assert r.x[p[0, 0]] == pytest.approx(12.0)  # x axis is an edge normal for n_d = 8
    # a vertex lies between the normals at 0 and 45 deg, at radius R / cos(pi/8)
    u = np.array([math.cos(math.pi / 8), math.sin(math.pi / 8)])
    m.add_cost(p[0], -u - np.array([-1.0, 0.0]))
    r = m.solve(time_limit_s=5.0)
    assert r.x is not None
    assert float(u @ (r.x[p[0]] - [2.0, 0.0])) == pytest.approx(10.0 / math.cos(math.pi / 8))
    assert in_work_area(r.x[p[0]], radius_m=10.0, n_d=8, center=(2.0, 0.0))
    assert not in_work_area([30.0, 0.0], radius_m=10.0, n_d=8)


def test_point_distances_match_single_calls() -> None:
    rng = np.random.default_rng(7)
    m = Milp()
    p = m.add_vars((3, 3), lb=-20.0, ub=20.0)
    pts = rng.uniform(-10, 10, (4, 3))
    d = add_point_distances(m, p, pts, n_d=8, cost=1.0)
    assert d.shape == (4, 3)
    assert m.num_rows == 4 * 3 * directions(3, 8).shape[0]
    m2 = Milp()
    p2 = m2.add_vars((3, 3), lb=-20.0, ub=20.0)
    singles = np.stack([add_distance(m2, p2, c, n_d=8) for c in pts])
    np.testing.assert_allclose(m.bounds(d)[0], m2.bounds(singles)[0])
    np.testing.assert_allclose(m.bounds(d)[1], m2.bounds(singles)[1])
    pv = rng.uniform(-15, 15, (3, 3))
    m.set_bounds(p, lb=pv, ub=pv)
    r = m.solve(time_limit_s=5.0)
    assert r.x is not None
    want = linear_distance(pv[None, :, :] - pts[:, None, :], n_d=8)
    np.testing.assert_allclose(r.x[d], want, atol=1e-7)


@settings(max_examples=100, deadline=None)
@given(
    center=st.lists(st.floats(-60, 60), min_size=3, max_size=3),
    width=st.lists(st.floats(0, 30), min_size=3, max_size=3),
    seed=st.integers(0, 2**16),
    dim=st.sampled_from([2, 3]),
)
def test_pruned_rows_keep_the_maximum(center: list[float], width: list[float], seed: int,
                                      dim: int) -> None:
    g = directions(dim, 8)
    lo = np.asarray(center[:dim]) - np.asarray(width[:dim])
    hi = np.asarray(center[:dim]) + np.asarray(width[:dim])
    target = np.array([3.0, -2.0, 1.0])[:dim]
    gt = (g @ target)[None, :]
    drop = dominated_directions(lo[None], hi[None], g, gt)[0]
    assert not drop.all()
    rng = np.random.default_rng(seed)
    pts = rng.uniform(lo, hi, (200, dim))
    full = np.max(pts @ g.T - gt, axis=1)
    kept = np.max(pts @ g[~drop].T - gt[:, ~drop], axis=1)
    np.testing.assert_allclose(kept, full, atol=1e-9)


def test_pruning_far_target_keeps_few_rows_and_same_optimum() -> None:
    for prune, expect_fewer in ((True, True), (False, False)):
        m = Milp()
        p = m.add_vars((1, 3), lb=[100.0, 40.0, 0.0], ub=[110.0, 50.0, 5.0])
        d = add_distance(m, p, np.zeros(3), n_d=8, cost=1.0, prune=prune)
        assert (m.num_rows < directions(3, 8).shape[0]) == expect_fewer
        r = m.solve(time_limit_s=5.0)
        assert r.x is not None
        assert r.x[d[0]] == pytest.approx(float(linear_distance(r.x[p[0]], n_d=8)))


@pytest.mark.parametrize("n_d", [4, 6, 8, 12, 16])
def test_3d_factor_matches_qhull(n_d: int) -> None:
    from scipy.spatial import HalfspaceIntersection

    g = directions(3, n_d)
    verts = HalfspaceIntersection(np.hstack([g, -np.ones((g.shape[0], 1))]),
                                  np.zeros(3)).intersections
    assert lower_factor(3, n_d) == pytest.approx(1.0 / np.linalg.norm(verts, axis=1).max())
