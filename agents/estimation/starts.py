"""Starting points of the weighted NLLSQ (3.24): escaping a wrong local minimum.

The estimator (:func:`agents.estimation.nllsq.estimate`) is a local solver,
warm-started from the vehicle's previous estimate; once that estimate sits in a
wrong basin (e.g. a ten times too small Q with an older, wider puff) new readings
rarely pull it out. Sec. 3.4.5 has the vehicles share their estimate theta_bar;
this module uses the shared estimates, and a small deterministic set of
data-derived starts, only as *starting points*: each candidate is scored by the
weighted SSE (3.24) of the own readings, and the thesis' weighted NLLSQ is
refined from the best one (see docs/numerics.md, "Estimator", "Starting points").

Everything here is a pure function of arrays (deterministic for given inputs).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from agents.estimation.nllsq import EstimateResult, EstimatorSettings, estimate, parameter_bounds
from agents.model.puff import N_THETA, PuffConstants, concentration
from agents.model.sensor import SensorModel

FloatArray = NDArray[np.float64]

FIXED_AGES_S: tuple[float, ...] = (20.0, 60.0, 150.0, 400.0)
"""Puff ages at the strongest reading [s] of the fixed starts (beyond the
earliest-positive-reading bound on t0)."""
FIXED_KX_M2_S: tuple[float, ...] = (3.0, 30.0)
"""Lateral diffusivities of the fixed starts [m^2/s]."""


@dataclass(frozen=True)
class StartSettings:
    """Options of :func:`estimate_with_starts`.

    Attributes:
        use_shared: score teammates' shared estimates as starting points.
        fixed_every: every ``fixed_every``-th update also refines from the best
            of :func:`fixed_starts` and keeps the lower cost; 0: never.
        fixed_min_readings: no fixed starts with fewer readings (with few
            readings far-away minima of equal cost exist; the damping prior of
            the estimator is meant to keep the fit near the previous estimate).
        switch_margin: a candidate replaces the own previous estimate as the start
            only if its cost ``1/2 sum r_i^2`` is lower by more than this (so two
            vehicles holding near-equal estimates do not swap back and forth).
    """

    use_shared: bool = True
    fixed_every: int = 10
    fixed_min_readings: int = 24
    switch_margin: float = 1.0

    def __post_init__(self) -> None:
        if self.fixed_every < 0:
            raise ValueError("fixed_every must be >= 0")
        if not self.switch_margin >= 0.0:
            raise ValueError("switch_margin must be >= 0")


def weighted_cost(theta: ArrayLike, points: FloatArray, values: FloatArray, *,
                  consts: PuffConstants, sensor: SensorModel) -> float:
    """``1/2 sum ((C(theta, p_i) - v_i) / sigma_i)^2`` of (3.24); inf if not finite."""
    r = (concentration(np.asarray(theta, dtype=float), points, consts) - values) \
        / sensor.weight_sigma(values)
    c = 0.5 * float(r @ r)
    return c if math.isfinite(c) else math.inf


def profile_q(theta: ArrayLike, points: FloatArray, values: FloatArray, *,
              consts: PuffConstants, sensor: SensorModel,
              settings: EstimatorSettings) -> FloatArray:
    """``theta`` with Q replaced by its weighted least-squares optimum (C is linear in Q)."""
    th = np.array(theta, dtype=float)
    th[0] = 1.0
    c1 = concentration(th, points, consts)
    w2 = 1.0 / sensor.weight_sigma(values) ** 2
    den = float(np.sum(w2 * c1 * c1))
    q = float(np.sum(w2 * c1 * values)) / den if den > 0.0 and math.isfinite(den) else math.nan
    lo, hi = settings.q_bounds_kg
    th[0] = min(max(q, lo), hi) if math.isfinite(q) else float(np.asarray(theta)[0])
    return th


def clip_to_bounds(theta: ArrayLike, points: FloatArray, values: FloatArray,
                   settings: EstimatorSettings) -> FloatArray:
    """``theta`` clipped into the estimator's box for these readings."""
    lo, hi = parameter_bounds(points, values, settings)
    return np.asarray(np.clip(np.asarray(theta, dtype=float), lo, hi))


def fixed_starts(points: FloatArray, values: FloatArray, *, consts: PuffConstants,
                 sensor: SensorModel, settings: EstimatorSettings) -> FloatArray:
    """A small fixed set of starts ``(len(FIXED_AGES_S) * len(FIXED_KX_M2_S), 6)``.

    The puff centre is put on the strongest reading (released upwind of it by
    the wind times the age, on the ground), for each age and K_x; t0 respects
    the earliest-positive-reading bound; Q is profiled (:func:`profile_q`).
    Empty ``(0, 6)`` if there is no positive reading.
    """
    pos = values > 0.0
    if not np.any(pos):
        return np.zeros((0, N_THETA))
    k = int(np.argmax(values))
    xs, ys, _, ts = (float(x) for x in points[k])
    t_first = float(np.min(points[pos, 3]))
    age_min = ts - (t_first - settings.t0_margin_s)
    u = consts.wind_m_s
    out = []
    for age in FIXED_AGES_S:
        a = age_min + age
        for kx in FIXED_KX_M2_S:
            th = np.array([1.0, kx, xs - u[0] * a, ys - u[1] * a, 0.0, ts - a])
            th = clip_to_bounds(th, points, values, settings)
            out.append(profile_q(th, points, values, consts=consts, sensor=sensor,
                                 settings=settings))
    return np.array(out)


def best_start(candidates: ArrayLike, points: FloatArray, values: FloatArray, *,
               consts: PuffConstants, sensor: SensorModel) -> tuple[int, float]:
    """Index and cost of the candidate (rows of ``(n, 6)``) with the lowest (3.24) cost.

    Ties go to the lowest index (deterministic); ``(-1, inf)`` if none is finite.
    """
    c = np.asarray(candidates, dtype=float).reshape(-1, N_THETA)
    best, cost = -1, math.inf
    for i, th in enumerate(c):
        if not np.all(np.isfinite(th)):
            continue
        ci = weighted_cost(th, points, values, consts=consts, sensor=sensor)
        if ci < cost:
            best, cost = i, ci
    return best, cost


def estimate_with_starts(points: ArrayLike, values: ArrayLike, theta_prev: ArrayLike,
                         shared: Sequence[ArrayLike] = (), *, update_index: int = 0,
                         consts: PuffConstants, sensor: SensorModel,
                         settings: EstimatorSettings | None = None,
                         starts: StartSettings | None = None) -> tuple[EstimateResult, str]:
    """:func:`estimate` refined from the best of the own estimate and the candidates.

    1. Score the own previous estimate and each shared estimate (clipped into
       the box) by the cost of the own readings; the start is the best one,
       the own estimate unless another is lower by ``switch_margin``.
    2. Refine by :func:`estimate` from that start (it is also the centre of the
       damping prior); if that fails and the start was not the own estimate,
       refine from the own estimate instead.
    3. Every ``fixed_every``-th update (``update_index % fixed_every == 0``,
       with at least ``fixed_min_readings`` readings), also refine from the
       best of :func:`fixed_starts` and keep the result with the lower data cost.

    Returns:
        (result, origin) with origin ``"own"``, ``"shared:<i>"`` (index into
        ``shared``) or ``"fixed:<j>"``: where the returned fit started.
    """
    st = settings or EstimatorSettings()
    ss = starts or StartSettings()
    p = np.asarray(points, dtype=float)
    v = np.asarray(values, dtype=float)
    own = np.asarray(theta_prev, dtype=float)
    start, origin = own, "own"
    if ss.use_shared and len(shared) and p.ndim == 2 and p.shape[0] == v.shape[0] \
            and np.all(np.isfinite(v)) and np.all(np.isfinite(p)):
        cands = np.array([clip_to_bounds(s, p, v, st) for s in shared])
        i, c = best_start(cands, p, v, consts=consts, sensor=sensor)
        c_own = weighted_cost(own, p, v, consts=consts, sensor=sensor) \
            if np.all(np.isfinite(own)) else math.inf
        if i >= 0 and c < c_own - ss.switch_margin:
            start, origin = cands[i], f"shared:{i}"
    res = estimate(p, v, start, consts=consts, sensor=sensor, settings=st)
    if not res.converged and origin != "own":
        res, origin = estimate(p, v, own, consts=consts, sensor=sensor, settings=st), "own"
    if ss.fixed_every and update_index % ss.fixed_every == 0 and np.any(v > 0.0) \
            and v.shape[0] >= ss.fixed_min_readings:
        fixed = fixed_starts(p, v, consts=consts, sensor=sensor, settings=st)
        j, _ = best_start(fixed, p, v, consts=consts, sensor=sensor)
        if j >= 0:
            alt = estimate(p, v, fixed[j], consts=consts, sensor=sensor, settings=st)
            if alt.converged and (not res.converged or alt.cost < res.cost - ss.switch_margin):
                res, origin = alt, f"fixed:{j}"
    return res, origin
