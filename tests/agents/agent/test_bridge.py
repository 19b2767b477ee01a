"""Bridge goal points (thesis sec. 4.6.2) and the link graph."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from agents.agent.bridge import (
    BridgeRole,
    anchor,
    bridge_goal,
    bridge_role,
    connected_fraction,
    link_components,
)
from agents.protocol.messages import State, Waypoints
from agents.protocol.scenario import parse_scenario


@dataclass
class K:
    state: State | None = None
    waypoints: Waypoints | None = None


def st(vid: str, t: float, pos: tuple[float, float, float],
       vel: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> State:
    return State(vehicle=vid, seq=int(t), t_s=t, kind="quadrotor", pos_enu_m=pos,
                 vel_enu_m_s=vel)


def role(**over: object) -> BridgeRole:
    kw: dict[str, object] = dict(connect=("s", "b"), sensors=frozenset({"s"}),
                                 starts_m=((0.0, 0.0, 10.0), (100.0, 0.0, 10.0)),
                                 lb_m=(-500.0, -500.0, 5.0), ub_m=(500.0, 500.0, 100.0))
    kw.update(over)
    return BridgeRole(**kw)  # type: ignore[arg-type]


def test_sensor_anchor_is_the_last_waypoint_while_the_sequence_runs() -> None:
    wp = Waypoints(vehicle="s", seq=0, t_s=10.0,
                   points=[(10.0, 0.0, 20.0, 12.0), (30.0, 5.0, 20.0, 16.0)])
    k = K(st("s", 10.0, (0.0, 0.0, 20.0), (5.0, 0.0, 0.0)), wp)
    assert anchor(k, (0, 0, 0), 11.0, sensor=True, max_extrapolation_s=10).tolist() == \
        [30.0, 5.0, 20.0]
    # a bridge neighbour's waypoints (if any) do not count: its position does
    assert anchor(k, (0, 0, 0), 11.0, sensor=False, max_extrapolation_s=10).tolist() == \
        [5.0, 0.0, 20.0]


def test_stale_neighbour_is_extrapolated_at_most_max_extrapolation() -> None:
    k = K(st("b", 10.0, (0.0, 0.0, 20.0), (2.0, 0.0, 0.0)))
    assert anchor(k, (0, 0, 0), 13.0, sensor=False, max_extrapolation_s=5).tolist() == \
        [6.0, 0.0, 20.0]
    assert anchor(k, (0, 0, 0), 100.0, sensor=False, max_extrapolation_s=5).tolist() == \
        [10.0, 0.0, 20.0]
    # expired sequence, state older than it: the last waypoint stands
    wp = Waypoints(vehicle="s", seq=0, t_s=10.0, points=[(50.0, 50.0, 30.0, 20.0)])
    old = K(st("s", 12.0, (0.0, 0.0, 20.0), (9.0, 0.0, 0.0)), wp)
    assert anchor(old, (0, 0, 0), 40.0, sensor=True, max_extrapolation_s=5).tolist() == \
        [50.0, 50.0, 30.0]
    # never heard: the start position
    assert anchor(None, (7, 8, 9), 40.0, sensor=True, max_extrapolation_s=5).tolist() == \
        [7.0, 8.0, 9.0]


def test_goal_is_the_clipped_midpoint_of_the_two_anchors() -> None:
    r = role()
    assert bridge_goal(r, 0.0, {}).tolist() == [50.0, 0.0, 10.0]
    known = {"s": K(st("s", 0.0, (-200.0, 0.0, 0.0))), "b": K(st("b", 0.0, (0.0, 40.0, 0.0)))}
    assert bridge_goal(r, 0.0, known).tolist() == [-100.0, 20.0, 5.0]  # z raised to lb
    with pytest.raises(ValueError, match="two different"):
        role(connect=("s", "s"))


def test_midpoint_rule_converges_to_the_thesis_evenly_spaced_targets() -> None:
    # chain s1 - b1 - b2 - b3 - s2 with static sensors, every bridge moving to its goal
    s1, s2 = np.array([0.0, 0.0, 50.0]), np.array([600.0, 300.0, 10.0])
    chain = ["s1", "b1", "b2", "b3", "s2"]
    pos = {"s1": s1, "s2": s2, "b1": np.array([0.0, 300.0, 30.0]),
           "b2": np.array([10.0, -50.0, 30.0]), "b3": np.array([590.0, 0.0, 30.0])}
    roles = {chain[i]: role(connect=(chain[i - 1], chain[i + 1]),
                            sensors=frozenset({"s1", "s2"}) & {chain[i - 1], chain[i + 1]},
                            starts_m=(tuple(pos[chain[i - 1]]), tuple(pos[chain[i + 1]])))
             for i in (1, 2, 3)}
    for _ in range(60):
        known = {v: K(st(v, 0.0, tuple(p))) for v, p in pos.items()}  # type: ignore[arg-type]
        for b, r in roles.items():
            pos[b] = bridge_goal(r, 0.0, known)
    for i, b in enumerate(("b1", "b2", "b3"), start=1):
        np.testing.assert_allclose(pos[b], s1 + i / 4 * (s2 - s1), atol=1e-3)


def test_bridge_role_from_the_scenario() -> None:
    doc = {"name": "b", "domain": {"x": [-100, 100], "y": [-100, 100], "z": [0, 50]},
           "duration": 10, "initial_estimate": {"Q": 1, "Kx": 1, "x0": 0, "y0": 0, "z0": 0,
                                                "t0": -1},
           "vehicles": [{"id": "s1", "kind": "quadrotor", "start": [0, 0, 10]},
                        {"id": "r", "kind": "quadrotor", "start": [10, 0, 10],
                         "role": "bridge", "connect": ["s1", "r2"]},
                        {"id": "r2", "kind": "quadrotor", "start": [20, 0, 10],
                         "role": "bridge", "connect": ["r", "s1"]}]}
    sc = parse_scenario(doc)
    assert bridge_role(sc, "s1") is None
    r = bridge_role(sc, "r")
    assert r is not None and r.connect == ("s1", "r2") and r.sensors == {"s1"}
    assert r.starts_m == ((0.0, 0.0, 10.0), (20.0, 0.0, 10.0))
    assert r.lb_m == (-100.0, -100.0, 5.0) and r.ub_m == (100.0, 100.0, 50.0)


def test_link_components_and_connected_fraction() -> None:
    comps = link_components({"a": (0, 0, 0), "b": (150, 0, 0), "c": (300, 0, 0),
                             "d": (900, 0, 0)}, 200.0)
    assert sorted(map(sorted, comps)) == [["a", "b", "c"], ["d"]]
    tr = {"a": [[0, 0, 0, 0], [1, 0, 0, 0]], "b": [[0, 150, 0, 0], [1, 150, 0, 0]],
          "c": [[0, 300, 0, 0], [1, 500, 0, 0]]}
    assert connected_fraction(tr, 200.0) == 0.5
    assert connected_fraction(tr, 200.0, pair=("a", "b")) == 1.0
    assert connected_fraction(tr, 200.0, pair=("a", "c")) == 0.5


def test_cascade_of_a_bridge_heads_for_the_midpoint_and_designs_nothing() -> None:
    from agents.agent.cascade import Cascade, StepInputs, settings_from_scenario
    from agents.protocol.messages import Odometry

    doc = {"name": "b", "domain": {"x": [-300, 300], "y": [-300, 300], "z": [0, 50]},
           "duration": 10, "initial_estimate": {"Q": 700, "Kx": 20, "x0": 40, "y0": 25,
                                                "z0": 1e-12, "t0": -70},
           "vehicles": [{"id": "s1", "kind": "quadrotor", "start": [-100, 0, 10]},
                        {"id": "s2", "kind": "quadrotor", "start": [100, 0, 10]},
                        {"id": "r", "kind": "quadrotor", "start": [0, -80, 10],
                         "role": "bridge", "connect": ["s1", "s2"]}],
           "objectives": {"waypoints": True, "checkpoints": False},
           "mpc": {"horizon": 5, "time_limit": 0.2}, "comm": {"range": 150}}
    sc = parse_scenario(doc)
    settings = settings_from_scenario(sc, "r")
    assert settings.bridge is not None and not settings.waypoints and not settings.checkpoints
    assert settings_from_scenario(sc, "s1").bridge is None
    c = Cascade(settings)
    # s2 is heard moving on, with a designed sequence whose last waypoint is (100, 60, 20)
    wp = Waypoints(vehicle="s2", seq=0, t_s=0.0, points=[(100.0, 40.0, 20.0, 4.0),
                                                         (100.0, 60.0, 20.0, 8.0)])
    heard: list[State | Waypoints] = [st("s1", 0.0, (-100.0, 0.0, 10.0)),
                                      st("s2", 0.0, (100.0, 0.0, 10.0)), wp]
    acts = c.step(0.0, StepInputs(state=Odometry(vehicle="r", seq=0, t_s=0.0,
                                                 pos_enu_m=(0.0, -80.0, 10.0),
                                                 vel_enu_m_s=(0.0, 0.0, 0.0)),
                                  received=heard))
    assert not any(isinstance(m, Waypoints) for m in acts.publish)
    assert c.waypoints is None
    v = np.asarray(acts.command.vel_enu_m_s)
    goal = np.array([0.0, 30.0, 15.0])  # midpoint of (-100, 0, 10) and (100, 60, 20)
    # 110 m north and 5 m up to go: full acceleration (u_max 3 m/s^2, dt 1 s) towards it
    # (x is free: the linearized distance is flat across the path's first metres)
    assert v[1] == pytest.approx(3.0, abs=0.05) and v[2] > 0.0
    assert goal[1] > 0.0


def test_connected_fraction_drops_lost_vehicles() -> None:
    # c is lost after t = 0: a and b alone are one component at t = 1
    tr = {"a": [[0, 0, 0, 0], [1, 0, 0, 0]], "b": [[0, 150, 0, 0], [1, 150, 0, 0]],
          "c": [[0, 900, 0, 0]]}
    assert connected_fraction(tr, 200.0) == 0.5
    assert connected_fraction(tr, 200.0, pair=("a", "c")) == 0.0
    assert np.isnan(connected_fraction({}, 200.0))
