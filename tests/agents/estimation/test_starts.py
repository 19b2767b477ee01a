"""Starting points of the estimator: shared estimates and fixed starts escape wrong basins."""

from __future__ import annotations

import numpy as np
import pytest

from agents.estimation.nllsq import EstimatorSettings, estimate, parameter_bounds
from agents.estimation.starts import (
    FIXED_AGES_S,
    FIXED_KX_M2_S,
    StartSettings,
    best_start,
    estimate_with_starts,
    fixed_starts,
    profile_q,
    weighted_cost,
)
from agents.model.puff import PuffConstants, concentration
from agents.model.sensor import SensorModel

SENSOR = SensorModel()
CONSTS = PuffConstants(kz_m2_s=0.2113, wind_m_s=(0.5, 0.0, 0.0))
TRUTH = np.array([1000.0, 12.0, 2.0, 5.0, 0.0, 0.0])
# Warm starts from which the plain local fit ends in a wrong basin on _two_passes()
# (found by a scan of random starts; cost there 122 and 774 instead of ~0).
BAD_STARTS = [np.array([8668.3, 60.0, 172.8, -154.0, 0.0, -42.8]),
              np.array([51250.2, 262.9, -194.1, 145.5, 0.0, 80.8])]


def _two_passes() -> tuple[np.ndarray, np.ndarray]:
    """40 noise-free readings of one UAV crossing the puff twice (y = 10 m, then -20 m)."""
    t = 100.0 + 2.0 * np.arange(40)
    x = -60.0 + 4.0 * (t - 100.0)
    y = np.where(t < 140.0, 10.0, -20.0)
    p = np.column_stack([x, y, np.full(40, 5.0), t])
    return p, concentration(TRUTH, p, CONSTS)


def test_weighted_cost_is_the_estimators_cost() -> None:
    p, v = _two_passes()
    r = estimate(p, v, TRUTH * 1.1, consts=CONSTS, sensor=SENSOR)
    assert weighted_cost(r.theta_hat, p, v, consts=CONSTS, sensor=SENSOR) == \
        pytest.approx(r.cost, rel=1e-9, abs=1e-20)
    bad = np.array(TRUTH)
    bad[0] = np.nan
    assert weighted_cost(bad, p, v, consts=CONSTS, sensor=SENSOR) == np.inf


def test_profile_q_recovers_q_on_exact_data() -> None:
    p, v = _two_passes()
    th = TRUTH.copy()
    th[0] = 5.0
    out = profile_q(th, p, v, consts=CONSTS, sensor=SENSOR, settings=EstimatorSettings())
    assert out[0] == pytest.approx(1000.0, rel=1e-9)
    np.testing.assert_array_equal(out[1:], TRUTH[1:])


def test_best_start_lowest_cost_first_index_on_ties_skips_non_finite() -> None:
    p, v = _two_passes()
    far = TRUTH * np.array([3.0, 1.0, 1.0, 1.0, 1.0, 1.0])
    nan = np.full(6, np.nan)
    assert best_start([far, nan, TRUTH, TRUTH], p, v, consts=CONSTS, sensor=SENSOR)[0] == 2
    assert best_start([nan], p, v, consts=CONSTS, sensor=SENSOR) == (-1, np.inf)


def test_fixed_starts_are_inside_the_bounds_and_deterministic() -> None:
    p, v = _two_passes()
    st = EstimatorSettings()
    f = fixed_starts(p, v, consts=CONSTS, sensor=SENSOR, settings=st)
    assert f.shape == (len(FIXED_AGES_S) * len(FIXED_KX_M2_S), 6)
    lo, hi = parameter_bounds(p, v, st)
    assert np.all(f >= lo) and np.all(f <= hi)
    np.testing.assert_array_equal(f, fixed_starts(p, v, consts=CONSTS, sensor=SENSOR,
                                                  settings=st))
    assert fixed_starts(p, np.zeros_like(v), consts=CONSTS, sensor=SENSOR,
                        settings=st).shape == (0, 6)


@pytest.mark.parametrize("bad", BAD_STARTS)
def test_shared_estimate_gets_a_stuck_fit_out_of_its_basin(bad: np.ndarray) -> None:
    p, v = _two_passes()
    plain = estimate(p, v, bad, consts=CONSTS, sensor=SENSOR)
    assert plain.cost > 10.0  # the premise: the local fit is stuck
    teammate = estimate(p, v, TRUTH * 1.2, consts=CONSTS, sensor=SENSOR).theta_hat
    off = StartSettings(fixed_every=0)
    res, origin = estimate_with_starts(p, v, bad, [BAD_STARTS[0] * 2.0, teammate],
                                       consts=CONSTS, sensor=SENSOR, starts=off)
    assert origin == "shared:1"
    assert res.converged and res.cost < 1e-6
    np.testing.assert_allclose(res.theta_hat[:4], TRUTH[:4], rtol=1e-4)


@pytest.mark.parametrize("bad", BAD_STARTS)
def test_fixed_starts_get_a_stuck_fit_out_without_teammates(bad: np.ndarray) -> None:
    p, v = _two_passes()
    res, origin = estimate_with_starts(p, v, bad, consts=CONSTS, sensor=SENSOR,
                                       starts=StartSettings(fixed_every=1))
    assert origin.startswith("fixed:")
    assert res.converged and res.cost < 1e-6
    # only every fixed_every-th update, from the first one on
    res3, origin3 = estimate_with_starts(p, v, bad, update_index=1, consts=CONSTS,
                                         sensor=SENSOR, starts=StartSettings(fixed_every=3))
    assert origin3 == "own" and res3.cost > 10.0


def test_worse_or_equal_candidates_leave_the_plain_estimator_unchanged() -> None:
    p, v = _two_passes()
    start = TRUTH * 1.1
    plain = estimate(p, v, start, consts=CONSTS, sensor=SENSOR)
    res, origin = estimate_with_starts(p, v, start, [BAD_STARTS[0], start * 1.0 + 1e-9],
                                       update_index=1, consts=CONSTS, sensor=SENSOR)
    assert origin == "own"
    np.testing.assert_array_equal(res.theta_hat, plain.theta_hat)


def test_too_few_readings_no_fixed_starts() -> None:
    p, v = _two_passes()
    res, origin = estimate_with_starts(p[:12], v[:12], BAD_STARTS[1], consts=CONSTS,
                                       sensor=SENSOR, starts=StartSettings(fixed_every=1))
    assert origin == "own"
    with pytest.raises(ValueError, match="fixed_every"):
        StartSettings(fixed_every=-1)
