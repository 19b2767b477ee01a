"""Communication bridge end to end (thesis sec. 4.6.2): real world and agent processes
over Zenoh on loopback, point-mass plant. Two sensors patrol checkpoints 170 m apart
with a 100 m radio; a third quadrotor between them keeps them linked only with the
bridge role, and relays each sensor's measurements to the other (multi-hop: the
sensors are out of each other's range after the first seconds)."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import pytest

from agents.agent.bridge import connected_fraction
from agents.protocol.scenario import Scenario, parse_scenario
from skyplume.simulate.runner import SimulateOptions, run_simulation

pytestmark = pytest.mark.slow

RANGE_M = 100.0


def scenario(*, bridge: bool) -> Scenario:
    relay: dict[str, Any] = {"id": "r", "kind": "quadrotor", "start": [0, 5, 10]}
    if bridge:
        relay.update(role="bridge", connect=["a", "b"])
    return parse_scenario({
        "name": "bridge-e2e", "domain": {"x": [-200, 200], "y": [-200, 200], "z": [0, 50]},
        "duration": 30, "seed": 7,
        "puff_truth": {"Q": 1000, "Kx": 12, "x0": 2, "y0": 5, "z0": 0, "t0": -100},
        "initial_estimate": {"Q": 700, "Kx": 20, "x0": 40, "y0": 25, "z0": 1e-12, "t0": -70},
        "vehicles": [{"id": "a", "kind": "quadrotor", "start": [-20, 0, 10]},
                     {"id": "b", "kind": "quadrotor", "start": [20, 0, 10]}, relay],
        "checkpoints": [{"id": "w", "position": [-85, 0, 10], "penalty": 50},
                        {"id": "e", "position": [85, 0, 10], "penalty": 50}],
        "objectives": {"waypoints": False, "checkpoints": True},
        "mpc": {"horizon": 6, "time_limit": 0.2}, "comm": {"range": RANGE_M},
        "plant": "point_mass"})


def run(tmp: Path, *, bridge: bool) -> dict[str, Any]:
    return run_simulation(scenario(bridge=bridge), SimulateOptions(timeout_s=300,
                                                                   log_dir=tmp / "logs"))


@pytest.fixture(scope="module")
def bridge_doc(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    return run(tmp_path_factory.mktemp("bridge"), bridge=True)


def test_bridge_keeps_the_sensors_linked_and_a_plain_teammate_does_not(
        tmp_path: Path, bridge_doc: dict[str, Any]) -> None:
    docs = {True: bridge_doc, False: run(tmp_path, bridge=False)}
    linked = {b: connected_fraction(d["trajectories"], RANGE_M, pair=("a", "b"))
              for b, d in docs.items()}
    with_role = docs[True]
    # the sensors still do their job: both checkpoints visited, nobody collides
    assert {c for _t, _v, c in with_role["visits"]} == {"w", "e"}
    assert with_role["collisions"] == 0
    assert {v for _t, v, _c in with_role["visits"]} <= {"a", "b"}  # the relay patrols nothing
    # a-r-b is a chain the whole mission; without the role the third vehicle patrols too
    assert linked[True] == 1.0 and with_role["linked_fraction"] == 1.0
    # without it the third vehicle is one more patroller: the pair is linked only while
    # it happens to be in between (26 % at a3de6e3; 81 % since the patrol heuristic's
    # look-ahead, 7d25667, leaves it idle between the two others)
    assert linked[False] < 0.9
    end = {v: tr[-1] for v, tr in with_role["trajectories"].items()}
    assert abs(end["r"][1]) < 15.0  # holding the midpoint between the sensors (x = 0)


def relayed(doc: dict[str, Any]) -> dict[str, int]:
    """Vehicle -> measurements of other origins relayed to it (its end-of-mission event)."""
    out = {}
    for v, _t, kind, detail in doc["events"]:
        if kind == "relay":
            m = re.match(r"(\d+) measurements of other origins relayed", detail)
            assert m is not None, detail
            out[v] = int(m.group(1))
    return out


def test_bridge_relays_each_sensors_measurements_to_the_other(
        bridge_doc: dict[str, Any]) -> None:
    doc = bridge_doc
    assert doc["linked_fraction"] > 0.9
    tr = doc["trajectories"]
    # a and b are out of each other's range most of the mission: only the relay links them
    apart = sum(1 for ra, rb in zip(tr["a"], tr["b"])
                if sum((x - y) ** 2 for x, y in zip(ra[1:4], rb[1:4])) ** 0.5 > RANGE_M)
    assert apart > 0.6 * len(tr["a"])
    total = doc["measurements"]
    held = doc["measurements_per_vehicle"]
    per_vehicle = total // 3
    # without relaying a sensor held its own, the relay's and what the other took while
    # in range (32 of 45 on this scenario); with it, everything but the last few in flight
    for v in ("a", "b"):
        assert held[v] >= total - 3, (v, held, total)
    n = relayed(doc)
    assert n["a"] >= per_vehicle // 2 and n["b"] >= per_vehicle // 2, n


def test_a_seeded_bridge_run_with_relaying_is_reproducible(
        tmp_path: Path, bridge_doc: dict[str, Any]) -> None:
    # relay queries answer from the replier's snapshot of the previous tick
    # (as_of_tick): the lockstep run stays deterministic for a seed
    again = run(tmp_path, bridge=True)
    assert again["trajectories"] == bridge_doc["trajectories"]
    assert again["measurements_per_vehicle"] == bridge_doc["measurements_per_vehicle"]
    assert relayed(again) == relayed(bridge_doc)


def relay_only_states(doc: dict[str, Any]) -> dict[str, dict[str, int]]:
    """Vehicle -> teammate -> States it learned from team views before hearing them."""
    out: dict[str, dict[str, int]] = {}
    for v, _t, kind, detail in doc["events"]:
        if kind == "relay":
            tail = detail.split("states known by relay only: ", 1)[1]
            out[v] = {} if tail == "none" else {
                w: int(n) for w, n in (item.split() for item in tail.split(", "))}
    return out


def test_relays_of_a_chain_know_the_far_sensor_through_each_other(tmp_path: Path) -> None:
    # a - r0 - r1 - b with a 120 m radio: r0 does not hear b, r1 does not hear a (200 m)
    # for the first ~15 s; they know them through each other's team view
    sc = parse_scenario({
        "name": "chain-e2e", "domain": {"x": [-300, 300], "y": [-300, 300], "z": [0, 50]},
        "duration": 16, "seed": 3,
        "puff_truth": {"Q": 1000, "Kx": 12, "x0": 2, "y0": 5, "z0": 0, "t0": -100},
        "initial_estimate": {"Q": 700, "Kx": 20, "x0": 40, "y0": 25, "z0": 1e-12, "t0": -70},
        "vehicles": [{"id": "a", "kind": "quadrotor", "start": [-150, 0, 10]},
                     {"id": "b", "kind": "quadrotor", "start": [150, 0, 10]},
                     {"id": "r0", "kind": "quadrotor", "start": [-50, 0, 10],
                      "role": "bridge", "connect": ["a", "r1"]},
                     {"id": "r1", "kind": "quadrotor", "start": [50, 0, 10],
                      "role": "bridge", "connect": ["r0", "b"]}],
        "objectives": {"waypoints": True, "checkpoints": False},
        "mpc": {"horizon": 6, "time_limit": 0.2}, "comm": {"range": 120},
        "plant": "point_mass"})
    doc = run_simulation(sc, SimulateOptions(timeout_s=300, log_dir=tmp_path / "logs"))
    tr = doc["trajectories"]

    def dist(u: str, w: str, k: int) -> float:
        return float(sum((x - y) ** 2 for x, y in zip(tr[u][k][1:4], tr[w][k][1:4])) ** 0.5)

    apart = {(u, w): sum(1 for k in range(len(tr[u])) if dist(u, w, k) > 120.0)
             for u, w in (("r0", "b"), ("r1", "a"))}
    assert min(apart.values()) >= 8, apart
    assert doc["linked_fraction"] == 1.0
    known = relay_only_states(doc)
    # one State per step while out of range (the first step or two: the start position)
    for (u, w), n in apart.items():
        assert known[u].get(w, 0) >= n - 3, (u, w, n, known)
    assert "a" not in known["r0"] and "b" not in known["r1"]  # heard directly all along
    # and the sensors, never in range of each other, hold each other's readings
    assert all(dist("a", "b", k) > 120.0 for k in range(len(tr["a"])))
    assert relayed(doc)["a"] >= 3 and relayed(doc)["b"] >= 3
