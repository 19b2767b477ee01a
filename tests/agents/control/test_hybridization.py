"""Hybridization NLP (2.8) for the fixed-wing heading nonlinearity vs Table 2.1."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import quad

from agents.control.hybridization import (
    OPTIMAL_8,
    TABLE_2_1,
    HybridizationOptions,
    hybridize,
    integrated_squared_error,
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
