"""Cheap candidate trajectories for the design NLP: initial guesses and fallbacks.

The design objective (3.31a) has many local optima and IPOPT converges much
faster from a good start, so :func:`design_waypoints` first scores a few
hundred feasible trajectories per vehicle with the exact criterion (numpy,
vectorized: ~1 ms) and starts the NLP from the best combination.

Candidates are rolled out with the same Euler models as the NLP:

* quadrotor: fly toward a goal, then toward a second goal from a switching step
  on (goals: the predicted puff centre, points around it, far points along
  fixed headings, random points within two puff radii); the desired velocity
  respects a braking distance so the box (incl. z_min) is never left;
* fixed-wing: piecewise-constant turn accelerations (two segments, five levels
  each) and a climb toward a goal altitude.

All randomness comes from a generator seeded with a constant, so the same
inputs give the same design.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from agents.model.puff import PuffConstants
from agents.vehicles.models import FixedWingSpec, QuadrotorSpec, VehicleSpec

_SEED = 20240611


def braking_distance(v: NDArray[np.float64] | float, a: float, dt: float
                     ) -> NDArray[np.float64]:
    """Euler braking travel ``dt * sum_j max(v - j a, 0)`` [m] from speed ``v >= 0``
    toward a wall, braking with velocity decrement ``a = dt u_max`` per step (the
    position still moves by ``dt v`` in the step the braking starts)."""
    vv = np.maximum(np.asarray(v, dtype=float), 0.0)
    m = np.floor(vv / a)
    return np.asarray(dt * ((m + 1.0) * vv - a * m * (m + 1.0) / 2.0))


def braking_coefficient(v_max: float, u_max: float, dt: float) -> float:
    """Slope c of the linear bound ``braking_distance(v) <= c v`` on [0, v_max]
    (the distance is convex and 0 at 0, so the chord bounds it)."""
    return float(braking_distance(v_max, dt * u_max, dt) / v_max)


def _safe_speed(dist: NDArray[np.float64], a: float | NDArray[np.float64], dt: float
                ) -> NDArray[np.float64]:
    """Largest speed toward a wall at distance ``dist`` from the NEXT position from
    which the Euler model can still stop before the wall (inverse of
    :func:`braking_distance`; the set it defines is invariant under braking)."""
    d = np.maximum(dist, 0.0)
    # breakpoints: braking_distance(m a) = dt a m (m+1) / 2; find the segment m, then
    # solve d = dt ((m+1) v - a m (m+1)/2) on it
    m = np.floor((np.sqrt(1.0 + 8.0 * d / (dt * a)) - 1.0) / 2.0)
    return np.asarray((d / dt + a * m * (m + 1.0) / 2.0) / (m + 1.0))


def terminal_rows(spec: VehicleSpec, dt: float) -> list[tuple[int, int, float]]:
    """Terminal braking condition of the design (recursive feasibility).

    Returns ``(position index, velocity index, c)`` triples: the last state must
    satisfy ``lo <= p + c v <= hi`` on these axes, which guarantees (via
    :func:`braking_coefficient`) that the vehicle can still brake inside the box,
    so the next design, started from an earlier state of this one, is feasible.
    Quadrotor: all three axes. Fixed-wing: altitude only (it cannot stop; its
    horizontal turn is not guaranteed -- the domain is large compared with its
    turn radius).
    """
    if isinstance(spec, QuadrotorSpec):
        c = braking_coefficient(spec.v_max_m_s, spec.u_max_m_s2, dt)
        return [(0, 3, c), (1, 4, c), (2, 5, c)]
    return [(2, 4, braking_coefficient(spec.vz_max_m_s, spec.uz_max_m_s2, dt))]


def _axis_control(p: NDArray[np.float64], v: NDArray[np.float64], v_des: NDArray[np.float64],
                  lo: NDArray[np.float64], hi: NDArray[np.float64], v_max: NDArray[np.float64],
                  u_max: NDArray[np.float64], dt: float,
                  terminal_c: float | None = None) -> NDArray[np.float64]:
    """Inputs (per axis, vectorized) tracking ``v_des`` inside the position box;
    ``terminal_c`` also imposes the terminal condition on the next state."""
    p1 = p + dt * v
    a = dt * u_max
    v_hi = np.minimum(v_max, _safe_speed(hi - p1, a, dt))
    v_lo = -np.minimum(v_max, _safe_speed(p1 - lo, a, dt))
    if terminal_c is not None:
        v_hi = np.minimum(v_hi, (hi - p1) / terminal_c)
        v_lo = np.maximum(v_lo, (lo - p1) / terminal_c)
    v1 = np.clip(v_des, v_lo, np.maximum(v_lo, v_hi))
    return np.asarray(np.clip((v1 - v) / dt, -u_max, u_max))


def quadrotor_candidates(spec: QuadrotorSpec, x0: NDArray[np.float64],
                         goals_a: NDArray[np.float64], goals_b: NDArray[np.float64],
                         switch: NDArray[np.int64], n_steps: int, dt: float,
                         lo: NDArray[np.float64], hi: NDArray[np.float64]
                         ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Roll out K goal-directed trajectories.

    Args:
        goals_a, goals_b: (K, 3) first and second goal [m].
        switch: (K,) step from which ``goals_b`` is used.

    Returns:
        States (K, N+1, 6) and inputs (K, N, 3).
    """
    k = goals_a.shape[0]
    xs = np.empty((k, n_steps + 1, 6))
    us = np.empty((k, n_steps, 3))
    xs[:, 0] = x0
    vmax = np.full(3, spec.v_max_m_s)
    umax = np.full(3, spec.u_max_m_s2)
    a = dt * spec.u_max_m_s2
    c = terminal_rows(spec, dt)[0][2]
    for j in range(n_steps):
        p, v = xs[:, j, 0:3], xs[:, j, 3:6]
        goal = np.where((j >= switch)[:, None], goals_b, goals_a)
        p1 = p + dt * v
        err = goal - p1
        # one vectorized call for the three safe speeds (goal, upper wall, lower
        # wall); identical to :func:`_axis_control` on the tracked velocity
        safe = np.minimum(vmax, _safe_speed(np.stack([np.abs(err), hi - p1, p1 - lo]), a, dt))
        v_des = np.sign(err) * safe[0]
        v_hi, v_lo = safe[1], -safe[2]
        if j == n_steps - 1:
            v_hi = np.minimum(v_hi, (hi - p1) / c)
            v_lo = np.maximum(v_lo, (lo - p1) / c)
        v1 = np.clip(v_des, v_lo, np.maximum(v_lo, v_hi))
        u = np.clip((v1 - v) / dt, -umax, umax)
        us[:, j] = u
        xs[:, j + 1, 0:3] = p + dt * v
        xs[:, j + 1, 3:6] = v + dt * u
    return xs, us


def fixed_wing_candidates(spec: FixedWingSpec, x0: NDArray[np.float64],
                          uomega: NDArray[np.float64], z_goal: NDArray[np.float64],
                          n_steps: int, dt: float, lo: NDArray[np.float64],
                          hi: NDArray[np.float64]
                          ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Roll out K fixed-wing trajectories.

    Args:
        uomega: (K, N) commanded turn accelerations [rad/s^2] (saturated here).
        z_goal: (K,) goal altitudes [m].

    Returns:
        States (K, N+1, 6) and inputs (K, N, 2).
    """
    k = uomega.shape[0]
    xs = np.empty((k, n_steps + 1, 6))
    us = np.empty((k, n_steps, 2))
    xs[:, 0] = x0
    s = spec.speed_m_s
    wmax, uwmax = spec.omega_max_rad_s, spec.uomega_max_rad_s2
    vzmax, uzmax = np.array([spec.vz_max_m_s]), np.array([spec.uz_max_m_s2])
    cz = terminal_rows(spec, dt)[0][2]
    for j in range(n_steps):
        x = xs[:, j]
        uw = np.clip(uomega[:, j], -uwmax, uwmax)
        uw = np.clip(uw, (-wmax - x[:, 5]) / dt, (wmax - x[:, 5]) / dt)
        z, vz = x[:, 2:3], x[:, 4:5]
        err = z_goal[:, None] - (z + dt * vz)
        vz_des = np.sign(err) * np.minimum(vzmax, _safe_speed(np.abs(err), dt * uzmax[0], dt))
        uz = _axis_control(z, vz, vz_des, lo[2:3], hi[2:3], vzmax, uzmax, dt,
                           cz if j == n_steps - 1 else None)[:, 0]
        us[:, j, 0] = uz
        us[:, j, 1] = uw
        nx = xs[:, j + 1]
        nx[:, 0] = x[:, 0] + dt * s * np.cos(x[:, 3])
        nx[:, 1] = x[:, 1] + dt * s * np.sin(x[:, 3])
        nx[:, 2] = x[:, 2] + dt * x[:, 4]
        nx[:, 3] = x[:, 3] + dt * x[:, 5]
        nx[:, 4] = x[:, 4] + dt * uz
        nx[:, 5] = x[:, 5] + dt * uw
    return xs, us


def first_position_bounds(spec: VehicleSpec, x0: NDArray[np.float64], dt: float,
                          lo: NDArray[np.float64], hi: NDArray[np.float64]
                          ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Position bounds of x^1, widened to contain its forced value.

    With Euler steps the first position ``p^1 = p^0 + dt v^0`` (and, for a
    fixed-wing, its heading) does not depend on any input; if the initial state
    heads out of the box (e.g. 1e-7 m below z_min after a previous design's
    rounding) the NLP would be infeasible for a constant, so its bound is
    widened to the forced value instead.
    """
    p1 = spec.euler_step(x0, np.zeros(spec.n_u), dt)[0:3]
    return np.minimum(lo, p1), np.maximum(hi, p1)


def violations(spec: VehicleSpec, xs: NDArray[np.float64], us: NDArray[np.float64],
               lo: NDArray[np.float64], hi: NDArray[np.float64], dt: float
               ) -> NDArray[np.float64]:
    """Largest violation per trajectory (K,) of the bounds of states x^1..x^N and
    inputs and of the terminal condition (:func:`terminal_rows`); the first
    position is checked against :func:`first_position_bounds`."""
    _, vhi = spec.velocity_bounds()  # velocity and input bounds are symmetric
    _, uhi = spec.input_bounds()
    s = xs[:, 1:]
    lo1, hi1 = first_position_bounds(spec, xs[0, 0], dt, lo, hi)
    p = s[..., 0:3]
    with np.errstate(invalid="ignore"):
        pos = np.maximum(lo - p, p - hi)
        pos[:, 0] = np.maximum(lo1 - p[:, 0], p[:, 0] - hi1)
        parts = [pos.max(axis=(1, 2)), (np.abs(s[..., 3:6]) - vhi).max(axis=(1, 2)),
                 (np.abs(us) - uhi).max(axis=(1, 2))]
        last = xs[:, -1]
        for ip, iv, c in terminal_rows(spec, dt):
            e = last[:, ip] + c * last[:, iv]
            parts.append(np.maximum(lo[ip] - e, e - hi[ip]))
    out = np.maximum(np.max(np.stack(parts), axis=0), 0.0)
    return np.where(np.isfinite(out), out, np.inf)


def candidates(spec: VehicleSpec, x0: NDArray[np.float64], theta: NDArray[np.float64],
               consts: PuffConstants, *, t_start_s: float, n_steps: int, dt: float,
               lo: NDArray[np.float64], hi: NDArray[np.float64], n_random: int
               ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Structured + ``n_random`` random candidate trajectories of one vehicle.

    Returns:
        States (K, N+1, 6) and inputs (K, N, n_u).
    """
    rng = np.random.default_rng(_SEED)
    age = max(t_start_s + 0.5 * n_steps * dt - theta[5], 1.0)
    centre = np.array([theta[2] + consts.wind_m_s[0] * age, theta[3] + consts.wind_m_s[1] * age])
    radius = math.sqrt(4.0 * theta[1] * age)  # 1/e horizontal radius of the puff [m]
    sigma_z = math.sqrt(4.0 * consts.kz_m2_s * age)
    if isinstance(spec, QuadrotorSpec):
        ring = np.linspace(0.0, 2.0 * math.pi, 8, endpoint=False)
        around = [np.array([centre[0], centre[1], lo[2]])]
        for f in (0.5, 1.0, 1.5):
            around += [np.array([centre[0] + f * radius * math.cos(a),
                                 centre[1] + f * radius * math.sin(a), lo[2]]) for a in ring]
        reach = n_steps * dt * spec.v_max_m_s
        far = [x0[0:3] + reach * np.array([math.cos(a), math.sin(a), 0.0]) for a in ring]
        far = [np.array([g[0], g[1], lo[2]]) for g in far]
        single = np.array(around + far)
        ga = [single, single]
        gb = [single, single]
        sw = [np.full(len(single), n_steps), np.full(len(single), n_steps)]
        # random two-goal paths through the puff region
        m = n_random
        r = radius * 2.0 * np.sqrt(rng.random((2, m)))
        ang = 2.0 * math.pi * rng.random((2, m))
        z = lo[2] + np.abs(rng.normal(0.0, 1.5 * sigma_z, (2, m)))
        pts = np.stack([centre[0] + r * np.cos(ang), centre[1] + r * np.sin(ang), z], axis=-1)
        ga.append(pts[0])
        gb.append(pts[1])
        sw.append(rng.integers(1, max(n_steps, 2), m))
        goals_a = np.clip(np.vstack(ga), lo, hi)
        goals_b = np.clip(np.vstack(gb), lo, hi)
        # the first two blocks: single goal at z_min and at the current altitude
        n1 = len(single)
        goals_a[n1:2 * n1, 2] = goals_b[n1:2 * n1, 2] = min(max(x0[2], lo[2]), hi[2])
        return quadrotor_candidates(spec, x0, goals_a, goals_b, np.concatenate(sw), n_steps,
                                    dt, lo, hi)
    levels = np.array([-1.0, -0.5, 0.0, 0.5, 1.0]) * spec.uomega_max_rad_s2
    half = max(n_steps // 2, 1)
    seqs, zg = [], []
    for za in (lo[2], float(np.clip(x0[2], lo[2], hi[2])), lo[2] + sigma_z):
        for l1 in levels:
            for l2 in levels:
                seqs.append(np.concatenate([np.full(half, l1), np.full(n_steps - half, l2)]))
                zg.append(za)
    rand = rng.uniform(-1.0, 1.0, (n_random // 4, n_steps)) * spec.uomega_max_rad_s2
    uomega = np.vstack([np.array(seqs), rand])
    z_goal = np.concatenate([np.array(zg), lo[2] + np.abs(rng.normal(0.0, sigma_z,
                                                                     n_random // 4))])
    return fixed_wing_candidates(spec, x0, uomega, np.clip(z_goal, lo[2], hi[2]), n_steps, dt,
                                 lo, hi)
