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
    RotorpyModel,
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


def test_rotorpy_rejects_unstable_substeps_and_bad_options() -> None:
    with pytest.raises(ValueError, match="substep_s"):
        RotorpyOptions(substep_s=0.1)
    with pytest.raises(ValueError, match="rk4_steps"):
        RotorpyOptions(rk4_steps=0)
    with pytest.raises(ValueError, match="integrator"):
        RotorpyOptions(integrator="euler")  # type: ignore[arg-type]


def _multirotor(aero: bool, **overrides: float) -> object:
    from rotorpy.vehicles.hummingbird_params import quad_params
    from rotorpy.vehicles.multirotor import Multirotor

    params = {**quad_params, "motor_noise_std": 0.0, **overrides}
    return Multirotor(params, control_abstraction="cmd_vel", aero=aero)


@pytest.mark.parametrize("aero", [True, False])
def test_rotorpy_model_is_rotorpys_own_derivative_and_cmd_vel_controller(aero: bool) -> None:
    from rotorpy.vehicles.multirotor import Multirotor

    # a non-zero flapping coefficient and a full inertia exercise every term
    mr: Multirotor = _multirotor(aero, k_flap=2e-6, Ixy=1e-4, Ixz=-2e-4, Iyz=5e-5)  # type: ignore
    model = RotorpyModel(mr)
    rng = _rng(11)
    clipped = 0
    for _ in range(50):
        q = rng.normal(size=4)
        q *= rng.uniform(0.95, 1.05) / np.linalg.norm(q)  # RK stages see non-unit q
        state = {"x": rng.normal(size=3), "v": 4.0 * rng.normal(size=3), "q": q,
                 "w": rng.normal(size=3), "wind": 2.0 * rng.normal(size=3),
                 "rotor_speeds": rng.uniform(200.0, 900.0, 4)}  # fmt: skip
        s = Multirotor._pack_state(state)
        om_cmd = rng.uniform(200.0, 900.0, 4)
        ref = mr._s_dot_fn(0.0, s, om_cmd)
        got = model.rigid_dot(list(s[:13]), list(state["rotor_speeds"]), tuple(state["wind"]))
        np.testing.assert_allclose(got, ref[:13], rtol=1e-9, atol=1e-9)
        state["q"] = q / np.linalg.norm(q)
        cmd_v = 5.0 * rng.normal(size=3)
        ref_cmd = np.clip(mr.get_cmd_motor_speeds(state, {"cmd_v": cmd_v}),
                          mr.rotor_speed_min, mr.rotor_speed_max)  # fmt: skip
        s[6:10] = state["q"]
        got_cmd = model.motor_command(list(s[:13]), (cmd_v[0], cmd_v[1], cmd_v[2]))
        np.testing.assert_allclose(got_cmd, ref_cmd, rtol=1e-9, atol=1e-7)
        clipped += any(c in (mr.rotor_speed_min, mr.rotor_speed_max) for c in got_cmd)
    assert 0 < clipped < 50  # both the clipped and the free allocation were compared


def test_rotorpy_model_advance_solves_the_motor_lag_exactly_and_is_fourth_order() -> None:
    from rotorpy.vehicles.multirotor import Multirotor
    from scipy.integrate import solve_ivp

    mr: Multirotor = _multirotor(True)  # type: ignore[assignment]
    model = RotorpyModel(mr)
    s0 = [0.0, 0.0, 10.0, 2.0, -1.0, 0.5, 0.05, -0.03, 0.2, 0.978, 0.4, -0.3, 0.1]
    n = math.sqrt(sum(x * x for x in s0[6:10]))
    s0[6:10] = [x / n for x in s0[6:10]]
    om0, om_cmd, wind = [500.0, 520.0, 480.0, 510.0], [600.0, 450.0, 620.0, 400.0], (1.0, 0.5, 0.0)
    h = 0.02  # the default substep; rotor commands 80-220 rad/s away from the speeds
    sol = solve_ivp(lambda t, y: mr._s_dot_fn(t, y, np.array(om_cmd)), (0.0, h),
                    np.r_[s0, wind, om0], method="DOP853", rtol=1e-12, atol=1e-12)  # fmt: skip
    exact = sol.y[:, -1]
    errs = []
    for steps in (1, 2, 4, 8):
        s, om = model.advance(list(s0), om0, om_cmd, wind, h, steps=steps)
        np.testing.assert_allclose(om, exact[16:], rtol=1e-9)  # exact rotor lag
        q = exact[6:10] / np.linalg.norm(exact[6:10])
        errs.append(max(np.max(np.abs(np.array(s[:6]) - exact[:6])),
                        np.max(np.abs(np.array(s[6:10]) - q)),
                        np.max(np.abs(np.array(s[10:13]) - exact[10:13]))))  # fmt: skip
    assert errs[0] < 5e-3  # body rates [rad/s] after a violent 20 ms motor transient
    # halving the step divides the error by ~16 (fourth order) once the 5 ms
    # motor transient is resolved; 8 would be third order
    ratios = [a / b for a, b in zip(errs, errs[1:])]
    assert min(ratios) > 9.0 and ratios[-1] > 12.0


def test_rotorpy_rk4_agrees_with_rotorpys_own_solve_ivp_step() -> None:
    from skyplume.bench.plants import command_profile

    cmds = command_profile(3, seed=3)
    ends = []
    for integrator in ("rk4", "solve_ivp"):
        o = RotorpyOptions(integrator=integrator, gust_sigma_m_s=0.5,  # type: ignore[arg-type]
                           wind_mean_m_s=(1.5, -0.5, 0.0))  # fmt: skip
        p = RotorpyPlant(PlantState(0.0, (0.0, 0.0, 10.0)), rng=_rng(4), options=o)
        traj = [p.step(c, 1.0) for c in cmds]
        ends.append(traj)
    for a, b in zip(*ends):
        assert math.dist(a.pos_enu_m, b.pos_enu_m) < 0.01
        assert math.dist(a.vel_enu_m_s, b.vel_enu_m_s) < 0.01
        assert a.heading_rad == pytest.approx(b.heading_rad, abs=1e-3)
    assert math.dist(ends[0][-1].pos_enu_m, (0.0, 0.0, 10.0)) > 1.0  # it did move


@pytest.mark.parametrize("substep_s", [0.02, 0.05])
def test_rotorpy_stays_stable_for_60_s_of_random_commands(substep_s: float) -> None:
    rng = _rng(21)
    p = RotorpyPlant(PlantState(0.0, (0.0, 0.0, 30.0)), rng=_rng(),
                     options=RotorpyOptions(substep_s=substep_s, gust_sigma_m_s=0.5))  # fmt: skip
    for _ in range(60):
        s = p.step(PlantCommand(tuple(rng.uniform(-8.0, 8.0, 3))), 1.0)  # type: ignore[arg-type]
        q = p._s[6:10]
        tilt = 2.0 * math.degrees(math.asin(min(1.0, math.hypot(q[0], q[1]))))
        assert tilt < 45.0
        assert max(abs(w) for w in p._s[10:13]) < 3.0  # no attitude oscillation
        assert np.all(np.abs(s.vel) < 8.0 * 1.3)
    last = (2.0, -1.0, 0.0)
    for _ in range(6):
        s = p.step(PlantCommand(last), 1.0)
    assert s.vel == pytest.approx(last, abs=0.3)  # with 0.5 m/s gusts


def test_rotorpy_velocity_step_settles() -> None:
    p = RotorpyPlant(PlantState(0.0, (0.0, 0.0, 10.0)), rng=_rng())
    errs = []
    for _ in range(40):
        s = p.step(PlantCommand((4.0, 0.0, -1.0)), 0.25)
        errs.append(math.dist(s.vel_enu_m_s, (4.0, 0.0, -1.0)))
    # slew 3 m/s^2: the set-point reaches the command at 1.37 s; settled by 4 s
    assert errs[3] > 1.0
    assert max(errs[16:]) < 0.1
    assert max(errs[-8:]) < 0.02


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
    assert make_plant(sc.vehicles[0], sc.plant, rng=_rng()).step(cmd, 1.0).vel_enu_m_s[0] > 0.5  # type: ignore[arg-type]


def test_dryden_gust_has_the_requested_intensity() -> None:
    g = DrydenGust(sigma_m_s=1.5, rng=_rng(5), length_m=50.0, airspeed_m_s=5.0)
    samples = np.array([g.step(0.5) for _ in range(20000)])
    assert samples.std(axis=0) == pytest.approx([1.5] * 3, rel=0.1)
    assert abs(samples.mean()) < 0.2
