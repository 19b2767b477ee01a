from __future__ import annotations

import math

import numpy as np
import pytest

from agents.protocol.messages import VelocityCommand
from agents.protocol.scenario import parse_scenario
from agents.sim.plants import (
    FixedWingPlant,
    PlantCommand,
    PlantState,
    PointMassOptions,
    PointMassPlant,
    RotorpyOptions,
    RotorpyPlant,
    make_plant,
)
from agents.sim.wind import DrydenGust


def _rng(seed: int = 0) -> np.random.Generator:
    return np.random.default_rng(seed)


def test_point_mass_follows_a_velocity_step_within_limits() -> None:
    p = PointMassPlant(PlantState(0.0, (0.0, 0.0, 10.0)), rng=_rng(),
                       options=PointMassOptions(noise_m_s2=0.0, a_max_m_s2=3.0))  # fmt: skip
    prev = p.state.vel
    for _ in range(100):
        s = p.step(PlantCommand((3.0, -2.0, 20.0)), 0.1)
        assert np.all(np.abs(s.vel - prev) <= 3.0 * 0.1 + 1e-9)  # acceleration limit
        prev = s.vel
    assert s.vel == pytest.approx((3.0, -2.0, 8.0), abs=1e-3)  # z clipped at v_max
    assert s.t_s == pytest.approx(10.0)
    assert s.pos[0] > 20.0 and s.pos[1] < -10.0


def test_point_mass_noise_comes_from_the_injected_rng() -> None:
    runs = []
    for seed in (1, 1, 2):
        p = PointMassPlant(PlantState(0.0, (0.0, 0.0, 10.0)), rng=_rng(seed))
        for _ in range(20):
            p.step(PlantCommand((1.0, 0.0, 0.0)), 0.5)
        runs.append(p.state.pos_enu_m)
    assert runs[0] == runs[1] and runs[0] != runs[2]


def test_rotorpy_follows_a_velocity_step_and_stays_stable_for_10_s() -> None:
    p = RotorpyPlant(PlantState(0.0, (0.0, 0.0, 10.0)), rng=_rng())
    tilt_ok = True
    for _ in range(10):
        s = p.step(PlantCommand((3.0, -2.0, 0.5)), 1.0)
        tilt_ok &= all(math.isfinite(x) for x in s.pos_enu_m)
    assert tilt_ok
    assert s.vel == pytest.approx((3.0, -2.0, 0.5), abs=0.05)
    # slew-limited ramp (3 m/s^2) then cruise: about 3*10 - 0.5 m east
    assert 27.0 < s.pos[0] < 30.0 and -20.0 < s.pos[1] < -17.5
    assert 14.0 < s.pos[2] < 15.5
    # then a stop: it brakes to hover
    for _ in range(2):
        s = p.step(PlantCommand(), 1.0)
    assert np.linalg.norm(s.vel) < 0.3


def test_rotorpy_with_gusts_is_reproducible_and_still_tracks() -> None:
    out = []
    for _ in range(2):
        p = RotorpyPlant(PlantState(0.0, (0.0, 0.0, 10.0)), rng=_rng(3),
                         options=RotorpyOptions(gust_sigma_m_s=1.0, wind_mean_m_s=(2.0, 0, 0)))
        for _ in range(2):
            s = p.step(PlantCommand((2.0, 0.0, 0.0)), 1.0)
        out.append(s.pos_enu_m)
    assert out[0] == out[1]
    assert s.vel == pytest.approx((2.0, 0.0, 0.0), abs=0.5)


def test_rotorpy_rejects_unstable_substeps() -> None:
    with pytest.raises(ValueError, match="substep_s"):
        RotorpyOptions(substep_s=0.1)


def test_fixed_wing_turns_with_a_finite_rate_and_climbs_with_lag() -> None:
    p = FixedWingPlant(PlantState(0.0, (0.0, 0.0, 50.0), (18.0, 0.0, 0.0), 0.0), rng=_rng())
    om = math.radians(9.0)
    rates = []
    for _ in range(40):
        s = p.step(PlantCommand((0.0, 0.0, 5.0), yaw_rate_rad_s=10 * om), 1.0)
        rates.append(s.yaw_rate_rad_s)
    # turn acceleration limited to 0.3 deg/s^2, rate saturates at 9 deg/s
    assert rates[0] == pytest.approx(math.radians(0.3), rel=1e-6)
    assert max(rates) == pytest.approx(om, rel=1e-3)
    assert all(b >= a - 1e-12 for a, b in zip(rates, rates[1:]))
    # climb rate clipped at vz_max = 2 m/s, reached with the 0.16 m/s^2 limit
    assert s.vel_enu_m_s[2] == pytest.approx(2.0, abs=1e-6)
    assert abs(math.hypot(s.vel_enu_m_s[0], s.vel_enu_m_s[1]) - 18.0) < 1e-6
    assert s.heading_rad != 0.0


def test_fixed_wing_drifts_with_the_wind() -> None:
    from agents.sim.plants import FixedWingOptions

    p = FixedWingPlant(PlantState(0.0, (0.0, 0.0, 50.0), (18.0, 0.0, 0.0), math.pi / 2),
                       options=FixedWingOptions(wind_m_s=(1.0, 0.0, 0.0)), rng=_rng())  # fmt: skip
    s = p.step(PlantCommand(), 10.0)
    assert s.pos_enu_m[0] == pytest.approx(10.0, abs=1e-6)
    assert s.pos_enu_m[1] == pytest.approx(180.0, abs=1e-6)


def test_make_plant_picks_the_scenario_plant(design_doc: dict) -> None:
    doc = dict(design_doc)
    doc["vehicles"] = [
        {"id": "q", "kind": "quadrotor", "start": [0, 0, 10], "plant": "point_mass"},
        {"id": "r", "kind": "quadrotor", "start": [0, 0, 10]},
        {"id": "f", "kind": "fixed_wing", "start": [0, 0, 50], "heading_deg": 90},
    ]
    sc = parse_scenario(doc)
    kinds = [type(make_plant(v, sc.plant, rng=_rng())).__name__ for v in sc.vehicles]
    assert kinds == ["PointMassPlant", "RotorpyPlant", "FixedWingPlant"]
    fw = make_plant(sc.vehicles[2], "rotorpy", rng=_rng())
    assert fw.state.vel_enu_m_s[1] == pytest.approx(18.0)
    # a VelocityCommand message can be passed straight in
    cmd = VelocityCommand(vehicle="q", seq=0, t_s=0.0, vel_enu_m_s=(1.0, 0.0, 0.0))
    assert make_plant(sc.vehicles[0], sc.plant, rng=_rng()).step(cmd, 1.0).vel_enu_m_s[0] > 0.5


def test_dryden_gust_has_the_requested_intensity() -> None:
    g = DrydenGust(sigma_m_s=1.5, rng=_rng(5), length_m=50.0, airspeed_m_s=5.0)
    samples = np.array([g.step(0.5) for _ in range(20000)])
    assert samples.std(axis=0) == pytest.approx([1.5] * 3, rel=0.1)
    assert abs(samples.mean()) < 0.2
