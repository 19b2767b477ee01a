"""Hybridization NLP (2.8) for the fixed-wing heading nonlinearity vs Table 2.1."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import quad

from agents.control.hybridization import (
    BOXED_8,
    OPTIMAL_8,
    TABLE_2_1,
    HybridizationOptions,
    hybridize,
    integrated_squared_error,
    max_deviation,
    optimal_values,
)


def _quad_objective(bp, zs, zc) -> float:
    total = 0.0
    for i in range(len(bp) - 1):

        def f(p: float) -> float:
            return float(
                (np.sin(p) - np.interp(p, bp, zs)) ** 2 + (np.cos(p) - np.interp(p, bp, zc)) ** 2
            )

        total += quad(f, bp[i], bp[i + 1], epsabs=1e-13)[0]
    return total


def test_closed_form_objective_matches_quadrature() -> None:
    rng = np.random.default_rng(1)
    bp = np.r_[-np.pi, np.sort(rng.uniform(-np.pi, np.pi, 5)), np.pi]
    zs, zc = rng.normal(size=7), rng.normal(size=7)
    assert integrated_squared_error(bp, zs, zc) == pytest.approx(_quad_objective(bp, zs, zc), 1e-9)


def test_nlp_reproduces_shipped_constants() -> None:
    sol = hybridize(HybridizationOptions(n_starts=3, seed=2))
    np.testing.assert_allclose(sol.breakpoints_rad, OPTIMAL_8.breakpoints_rad, atol=1e-6)
    np.testing.assert_allclose(sol.sin_values, OPTIMAL_8.sin_values, atol=1e-6)
    np.testing.assert_allclose(sol.cos_values, OPTIMAL_8.cos_values, atol=1e-6)
    assert sol.objective == pytest.approx(3.8332063e-3, rel=1e-6)
    # periodicity constraint z^{1,l} = z^{8,u}
    assert sol.sin_values[0] == sol.sin_values[-1]
    assert sol.cos_values[0] == sol.cos_values[-1]


@pytest.mark.parametrize("seed", [5, 11])
def test_random_starts_reach_the_same_optimum(seed: int) -> None:
    sol = hybridize(HybridizationOptions(n_starts=1, uniform_first=False, seed=seed))
    assert sol.objective == pytest.approx(OPTIMAL_8.objective, rel=1e-8)
    np.testing.assert_allclose(np.diff(sol.breakpoints_rad), np.pi / 4, atol=1e-6)


def test_table_2_1_is_not_a_minimizer_of_2_8() -> None:
    """Why we do not assert the NLP against the printed table (docstring of the module)."""
    assert TABLE_2_1.objective == pytest.approx(7.1133e-3, rel=1e-3)
    assert TABLE_2_1.objective > 1.8 * OPTIMAL_8.objective
    # Even the knot values alone are not optimal for the printed breakpoints.
    fixed = optimal_values(TABLE_2_1.breakpoints_rad)
    assert fixed.objective < 0.75 * TABLE_2_1.objective
    gap = max(
        np.max(np.abs(np.subtract(fixed.sin_values, TABLE_2_1.sin_values))),
        np.max(np.abs(np.subtract(fixed.cos_values, TABLE_2_1.cos_values))),
    )
    assert gap > 0.05


def _oriented_like_table(sol):
    """The bounded optimum is unique up to the mirror phi -> -phi; pick the table's side."""
    m = sol.mirrored()
    return m if max_deviation(m, TABLE_2_1)[0] < max_deviation(sol, TABLE_2_1)[0] else sol


def test_bounded_nlp_reproduces_boxed_constants() -> None:
    sol = _oriented_like_table(hybridize(HybridizationOptions(value_bound=1.0, n_starts=4)))
    d_bp, d_z = max_deviation(sol, BOXED_8)
    assert d_bp < 1e-6 and d_z < 1e-6
    assert sol.objective == pytest.approx(6.4718319e-3, rel=1e-6)
    assert max(np.max(np.abs(sol.sin_values)), np.max(np.abs(sol.cos_values))) <= 1.0 + 1e-7
    # four knots on the bound (at -pi: cos, then sin, cos, sin)
    on_bound = np.isclose(np.abs(np.r_[sol.sin_values[:-1], sol.cos_values[:-1]]), 1.0, atol=1e-6)
    assert int(on_bound.sum()) == 4


@pytest.mark.parametrize("seed", [3, 7])
def test_bounded_random_starts_reach_the_same_optimum(seed: int) -> None:
    opts = HybridizationOptions(value_bound=1.0, n_starts=1, uniform_first=False, seed=seed)
    sol = _oriented_like_table(hybridize(opts))
    assert sol.objective == pytest.approx(BOXED_8.objective, rel=1e-6)
    assert max(max_deviation(sol, BOXED_8)) < 1e-5


def test_bound_moves_the_optimum_toward_table_2_1() -> None:
    """The value bound is what gives the table's shape; distances as in docs/numerics.md."""
    d_free = max_deviation(OPTIMAL_8, TABLE_2_1)
    d_box = max_deviation(BOXED_8, TABLE_2_1)
    assert d_free[0] == pytest.approx(0.3644, abs=1e-4)
    assert d_box[0] == pytest.approx(0.0509, abs=1e-3)
    assert d_box[1] == pytest.approx(0.0482, abs=1e-3)
    widths_box, widths_table = np.diff(BOXED_8.breakpoints_rad), np.diff(TABLE_2_1.breakpoints_rad)
    assert np.max(np.abs(widths_box - widths_table)) < 0.07


@pytest.mark.xfail(strict=True, reason="issue 3: no formulation of (2.8) found that gives Table "
                   "2.1 within 1e-3 (closest: value bound [-1,1], 0.051/0.048; docs/numerics.md)")
def test_nlp_regenerates_table_2_1_within_1e_3() -> None:
    sol = _oriented_like_table(hybridize(HybridizationOptions(value_bound=1.0, n_starts=4)))
    d_bp, d_z = max_deviation(sol, TABLE_2_1)
    assert d_bp < 1e-3 and d_z < 1e-3


def test_bad_value_bound_is_rejected() -> None:
    with pytest.raises(ValueError, match="value_bound"):
        hybridize(HybridizationOptions(value_bound=0.0))


def test_mirrored_fit_has_same_objective() -> None:
    m = TABLE_2_1.mirrored()
    assert m.breakpoints_rad[1] == pytest.approx(-2.2449)
    assert integrated_squared_error(m.breakpoints_rad, m.sin_values, m.cos_values) == pytest.approx(
        TABLE_2_1.objective, rel=1e-12
    )
    assert m.mirrored() == TABLE_2_1


def test_table_2_1_stored_as_sin_cos() -> None:
    # The printed pairs are (cos, sin); stored in (sin, cos) they follow the functions.
    phi = np.asarray(TABLE_2_1.breakpoints_rad)
    assert np.max(np.abs(np.asarray(TABLE_2_1.sin_values) - np.sin(phi))) < 0.1
    assert np.max(np.abs(np.asarray(TABLE_2_1.cos_values) - np.cos(phi))) < 0.1
    assert TABLE_2_1.breakpoints_rad[5] == pytest.approx(0.4518)
    assert TABLE_2_1.cos_values[5] == pytest.approx(0.9497)
    assert TABLE_2_1.sin_values[5] == pytest.approx(0.4635)


def test_fixed_breakpoint_values_minimize_objective() -> None:
    fixed = optimal_values(TABLE_2_1.breakpoints_rad)
    rng = np.random.default_rng(0)
    for _ in range(20):
        ds = rng.normal(scale=1e-3, size=9)
        dc = rng.normal(scale=1e-3, size=9)
        ds[-1], dc[-1] = ds[0], dc[0]
        pert = integrated_squared_error(
            fixed.breakpoints_rad,
            np.add(fixed.sin_values, ds),
            np.add(fixed.cos_values, dc),
        )
        assert pert > fixed.objective


def test_pwa_evaluate_and_partition() -> None:
    h = OPTIMAL_8
    assert h.partition_of(-np.pi) == 0
    assert h.partition_of(0.1) == 4
    assert h.partition_of(np.pi - 1e-9) == 7
    assert h.partition_of(np.pi + 0.1) == 0  # wraps
    m_sin, c_sin, m_cos, c_cos = h.slopes_offsets()
    phi = np.linspace(-np.pi, np.pi - 1e-9, 101)
    i = h.partition_of(phi)
    np.testing.assert_allclose(h.evaluate(phi)[:, 0], m_sin[i] * phi + c_sin[i], atol=1e-12)
    np.testing.assert_allclose(h.evaluate(phi)[:, 1], m_cos[i] * phi + c_cos[i], atol=1e-12)
    assert np.max(np.abs(h.evaluate(phi)[:, 0] - np.sin(phi))) < 0.06
