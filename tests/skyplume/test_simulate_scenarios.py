"""The shipped scenarios, the process table and the pure parts of the result document."""

from __future__ import annotations

from pathlib import Path

import pytest

from agents.protocol.messages import CheckpointSpec
from agents.protocol.scenario import parse_scenario
from skyplume.simulate.processes import mission_table
from skyplume.simulate.result import separations, true_penalties

SCENARIOS = Path(__file__).parents[2] / "scenarios"
REQUIRED = {
    "table41_waypoints", "table41_checkpoints", "table41_both",
    "table31_1uav", "table31_2uav", "table31_3uav", "fig314_heterogeneous",
    "sec461_fixed_wing_pair", "sec462_communication_bridge", "patrol_10uav_20cp",
}  # fmt: skip


@pytest.mark.parametrize("path", sorted(SCENARIOS.glob("*.json")), ids=lambda p: p.stem)
def test_every_shipped_scenario_parses_and_can_be_simulated(path: Path) -> None:
    sc = parse_scenario(path.read_text())
    assert sc.puff_truth is not None
    assert sc.objectives.waypoints or sc.checkpoints


def test_the_thesis_cases_are_all_shipped() -> None:
    assert REQUIRED <= {p.stem for p in SCENARIOS.glob("*.json")}
    t41 = {k: parse_scenario((SCENARIOS / f"table41_{k}.json").read_text())
           for k in ("waypoints", "checkpoints", "both")}
    assert [(s.objectives.waypoints, s.objectives.checkpoints) for s in t41.values()] == \
        [(True, False), (False, True), (True, True)]
    assert all(len(s.checkpoints) == 5 and len(s.vehicles) == 2 for s in t41.values())
    patrol = parse_scenario((SCENARIOS / "patrol_10uav_20cp.json").read_text())
    assert len(patrol.vehicles) == 10 and len(patrol.checkpoints) == 20
    kinds = {v.kind for v in parse_scenario(
        (SCENARIOS / "fig314_heterogeneous.json").read_text()).vehicles}
    assert kinds == {"quadrotor", "fixed_wing"}


def test_process_table_lists_the_world_and_one_agent_per_vehicle() -> None:
    t = mission_table("m1", "tcp/127.0.0.1:7000", ["uav0", "uav1"], fast=True)
    assert [p.name for p in t] == ["world", "agent:uav0", "agent:uav1"]
    assert t[0].critical and not t[1].critical
    assert "--fast" in t[1].argv and "--speed" not in t[0].argv
    assert t[2].argv[-4:] == ("uav1", "--zenoh", "tcp/127.0.0.1:7000", "--fast")
    slow = mission_table("m1", "tcp/127.0.0.1:7000", ["uav0"], fast=False, speed=4.0)
    assert slow[0].argv[-2:] == ("--speed", "4.0") and "--fast" not in slow[1].argv
    effort = mission_table("m1", "tcp/127.0.0.1:7000", ["uav0"], fast=True, mpc_effort=3)
    assert effort[1].argv[-3:] == ("--fast", "--mpc-effort", "3")
    # the effort is a lockstep setting only
    live = mission_table("m1", "tcp/127.0.0.1:7000", ["uav0"], fast=False, mpc_effort=3)
    assert "--mpc-effort" not in live[1].argv


def test_true_penalties_follow_the_trajectories_and_the_edits() -> None:
    cps = [CheckpointSpec(id="a", position=(0, 0, 10), penalty=3),
           CheckpointSpec(id="b", position=(50, 0, 10), penalty=0)]
    times = [0.0, 1.0, 2.0, 3.0]
    pos = {"v": {0.0: (40, 0, 10), 1.0: (20, 0, 10), 2.0: (1, 0, 10), 3.0: (20, 0, 10)}}
    edit = [CheckpointSpec(id="a", position=(0, 0, 10), priority=5.0)]
    pens, visits = true_penalties(times, pos, [(0.0, cps), (3.0, edit)], d_check_m=5.0)
    assert pens == [{"a": 3, "b": 0}, {"a": 4, "b": 1}, {"a": 0, "b": 2}, {"a": 5}]
    assert visits == [(2.0, "v", "a")]


def test_separation_counts_each_close_approach_once() -> None:
    times = [0.0, 1.0, 2.0, 3.0]
    pos: dict[str, dict[float, tuple[float, float, float]]] = {
        "a": {t: (0, 0, 10) for t in times},
           "b": {0.0: (10, 0, 10), 1.0: (1, 0, 10), 2.0: (1.5, 0, 10), 3.0: (9, 0, 10)}}
    d, n = separations(times, pos, d_col_m=2.0)
    assert d == pytest.approx(1.0) and n == 1


def test_ch4_summary_averages_runs_per_variant() -> None:
    from skyplume.reproduce.ch4 import summarize

    def run(r: list[float], pmax: list[float]) -> dict[str, object]:
        return {"times": [0.0, 1.0], "rmse": r, "crlb_rmse": [None, 2.0], "penalty_max": pmax,
                "penalty_mean": [1.0, 1.0], "min_separation": 3.0, "collisions": 0,
                "realtime_factor": 2.0, "vehicles_lost": {}}

    data = {"variants": {"both": [run([10.0, 4.0], [5.0, 7.0]), run([10.0, 2.0], [5.0, 9.0])]}}
    s = summarize(data)["both"]
    assert s["rmse_mean"] == [10.0, 3.0] and s["rmse_min"] == [10.0, 2.0]
    assert s["penalty_max_mean"] == [5.0, 8.0] and s["final_rmse_mean"] == 3.0
    assert s["time_avg_penalty_max"] == pytest.approx(6.5)
