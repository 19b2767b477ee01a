"""Fixed-wing safety envelope, encounter separation and safe manoeuvre (closed loop, MPC alone).

The closed loops fly the smooth model (2.27) (:func:`step_nonlinear`, 10
substeps per control step) on the MPC's commands; no plant lags.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from agents.control.fixed_wing import (
    FixedWing,
    FixedWingSafety,
    add_encounter_separation,
    joint_maneuver,
    step_nonlinear,
    turn_lookahead_s,
)
from agents.control.milp import Milp
from agents.control.mpc import MpcController, MpcSettings, VehicleView
from agents.control.problem import SubsystemProblem
from agents.vehicles.models import FixedWingSpec

SPEC = FixedWingSpec()
LB = (-500.0, -500.0, 0.0)
UB = (500.0, 500.0, 150.0)


def _loop(model: FixedWing, x0: np.ndarray, goal: np.ndarray, steps: int,
          **overrides: Any) -> tuple[np.ndarray, list[str]]:
    kw: dict[str, Any] = dict(dt_s=1.0, horizon=10, d_col_m=2.0, time_limit_s=2.0,
                              domain_lb_m=LB, domain_ub_m=UB)
    kw.update(overrides)
    ctrl = MpcController(MpcSettings(**kw))
    x = x0.copy()
    traj = [x.copy()]
    status: list[str] = []
    for _ in range(steps):
        cmd = ctrl.step(VehicleView("fw0", model, x.copy(), goal))
        status.append(cmd.status)
        for _ in range(10):
            x = step_nonlinear(model.spec, x, cmd.control, 0.1)
            traj.append(x.copy())
    return np.array(traj), status


def test_turn_lookahead_matches_table_3_1() -> None:
    # 90 deg from straight flight at 0.3 deg/s^2: ~24.5 s, ~19 s of forward travel
    t = turn_lookahead_s(SPEC, lag_s=0.0)
    assert 17.0 < t < 21.0
    assert FixedWingSafety().climb_stop_s(SPEC) == 2.0 / (2 * 0.5 * 0.16) + 1.0
    assert FixedWingSafety(accel_factor=1.0).climb_stop_s(SPEC) == 2.0 / 0.32 + 1.0


def test_dive_probe_stays_above_the_floor_margin() -> None:
    # descending at the limit toward a waypoint on the ground 1.5 km ahead:
    # the plan must level off at the floor margin (5 m), not dive into it
    x0 = np.array([-400.0, 0.0, 30.0, 0.0, -2.0, 0.0])
    goal = np.array([1100.0, 0.0, 0.0])
    dom = dict(domain_lb_m=(-2000.0, -2000.0, 0.0), domain_ub_m=(2000.0, 2000.0, 150.0))
    traj, status = _loop(FixedWing(), x0, goal, 60, **dom)
    assert "fallback" not in status
    assert traj[:, 2].min() >= 5.0 - 0.3
    # without the envelope the same loop goes below the margin (or the ground)
    bare, _ = _loop(FixedWing(safety=None), x0, goal, 30, **dom)
    assert bare[:, 2].min() < 5.0 - 0.3


def test_level_flight_holds_altitude_toward_a_far_waypoint() -> None:
    # waypoint at the own altitude 1.5 km ahead: nothing to gain by diving
    x0 = np.array([-500.0, 0.0, 20.0, 0.0, 0.0, 0.0])
    goal = np.array([1000.0, 0.0, 20.0])
    dom = dict(domain_lb_m=(-2000.0, -2000.0, 0.0), domain_ub_m=(2000.0, 2000.0, 150.0))
    traj, _ = _loop(FixedWing(), x0, goal, 20, **dom)
    assert np.abs(traj[:, 2] - 20.0).max() < 1.0


def test_edge_probe_turns_back_inside_the_domain() -> None:
    # flying at the +x edge (500 m) with the waypoint far outside it
    x0 = np.array([0.0, 0.0, 50.0, 0.0, 0.0, 0.0])
    goal = np.array([2000.0, 0.0, 50.0])
    traj, status = _loop(FixedWing(), x0, goal, 70)
    assert "fallback" not in status
    assert traj[:, 0].max() <= 500.0
    assert np.abs(traj[:, 1]).max() <= 500.0
    # it turned back: heading toward -x at some point after the edge
    assert np.any(np.cos(traj[:, 3]) < -0.5)


def test_encounter_separation_is_the_same_from_both_sides() -> None:
    fw = FixedWing()
    a = np.array([-400.0, 0.0, 40.0, 0.0, 0.0, 0.0])
    b = np.array([400.0, 10.0, 40.0, math.pi, 0.0, 0.0])
    rows = []
    for order in ((a, b), (b, a)):
        prob = SubsystemProblem.build([fw, fw], list(order), horizon=10, dt_s=1.0)
        out = add_encounter_separation(prob, d_col_m=30.0)
        assert len(out) == 1
        i, j, m_hat, need, _ = out[0]
        rows.append((i, j, m_hat, need))
    # the miss vector: +y (b passes 10 m to the left of a); flipped with the order
    assert np.allclose(rows[0][2], [0.0, 1.0, 0.0], atol=1e-9)
    assert np.allclose(rows[1][2], -rows[0][2])
    assert rows[0][3] == 40.0
    # diverging pairs or ones already apart get nothing
    far = np.array([400.0, 200.0, 40.0, math.pi, 0.0, 0.0])
    prob = SubsystemProblem.build([fw, fw], [a, far], horizon=10, dt_s=1.0)
    assert add_encounter_separation(prob, d_col_m=30.0) == []
    away = np.array([400.0, 10.0, 40.0, 0.0, 0.0, 0.0])
    prob = SubsystemProblem.build([fw, fw], [a, away], horizon=10, dt_s=1.0)
    assert add_encounter_separation(prob, d_col_m=30.0) == []


def test_head_on_pair_keeps_d_col() -> None:
    # sec. 4.6.1 / scenario sec461: 800 m apart, tracks 10 m apart, d_col 30 m
    fw = FixedWing()
    st = MpcSettings(dt_s=1.0, horizon=10, d_col_m=30.0, max_subsystem=2, time_limit_s=1.0)
    states = [np.array([-400.0, 0.0, 40.0, 0.0, 0.0, 0.0]),
              np.array([400.0, 10.0, 40.0, math.pi, 0.0, 0.0])]
    goals = [np.array([1400.0, 10.0, 40.0]), np.array([-1400.0, 0.0, 40.0])]
    ctrls = [MpcController(st) for _ in states]
    smin = math.inf
    statuses = []
    for _ in range(34):
        views = [VehicleView(f"fw{i}", fw, states[i].copy(), goals[i]) for i in range(2)]
        cmds = [ctrls[i].step(views[i], [views[1 - i]]) for i in range(2)]
        statuses += [c.status for c in cmds]
        for _ in range(10):
            states = [step_nonlinear(SPEC, states[i], cmds[i].control, 0.1) for i in range(2)]
            smin = min(smin, float(np.linalg.norm(states[0][:3] - states[1][:3])))
    assert states[0][0] > states[1][0]  # they have passed each other
    assert smin >= 30.0
    assert "fallback" not in statuses


def test_joint_maneuver_alone_climbs_away_from_the_ground() -> None:
    fw = FixedWing()
    own = VehicleView("fw0", fw, np.array([0.0, 0.0, 12.0, 0.0, -1.5, 0.0]))
    res = joint_maneuver(own, [], dt_s=1.0, horizon=10, d_col_m=30.0, domain=(LB, UB))
    assert res is not None
    rates, u0, plan, sep = res
    assert u0[0] > 0  # pulls up
    assert plan[:, 2].min() > 4.9  # 12 m - 1.5^2 / (2 * 0.16) m: the hardest pull-up
    assert math.isinf(sep)


def test_joint_maneuver_turns_inward_at_the_edge_and_ignores_far_teammates() -> None:
    fw = FixedWing()
    own = VehicleView("fw0", fw, np.array([300.0, 0.0, 50.0, 0.0, 0.0, 0.0]))
    far = VehicleView("fw1", fw, np.array([-300.0, 300.0, 50.0, 0.0, 0.0, 0.0]))
    res = joint_maneuver(own, [far], dt_s=1.0, horizon=10, d_col_m=30.0, domain=(LB, UB))
    assert res is not None
    rates, u0, plan, sep = res
    assert abs(u0[1]) > 0  # turns (either way) instead of holding heading out
    assert math.isinf(sep)  # the teammate 670 m away is not considered
    # with a close teammate the separation is what is ranked after the ground
    near = VehicleView("fw1", fw, np.array([450.0, 5.0, 50.0, math.pi, 0.0, 0.0]))
    res2 = joint_maneuver(own, [near], dt_s=1.0, horizon=10, d_col_m=30.0, domain=(LB, UB))
    assert res2 is not None and math.isfinite(res2[3])


def test_envelope_keeps_the_model_feasible_from_an_unsafe_state() -> None:
    # already below the margin and descending, outside the domain: soft rows only
    fw = FixedWing()
    m = Milp()
    vv = fw.add_to(m, horizon=10, dt_s=1.0, x0=[600.0, 0.0, 2.0, 0.0, -2.0, 0.0],
                   pos_lb=np.array(LB), pos_ub=np.array(UB))
    res = m.solve(time_limit_s=10.0)
    assert res.ok and res.x is not None
    # the cheapest plan pulls up as hard as allowed: -2 + 10 * 0.16 m/s
    assert res.x[vv.extra["rates"][-1, 0]] == pytest.approx(-0.4, abs=1e-6)
