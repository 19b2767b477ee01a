from __future__ import annotations

import json
from pathlib import Path

import pytest

from agents.protocol.scenario import FixedWing, ScenarioError, parse_scenario

EXAMPLE = Path(__file__).with_name("design_example.json")


def example() -> dict:
    return json.loads(EXAMPLE.read_text())


def test_design_example_parses() -> None:
    s = parse_scenario(EXAMPLE.read_text())
    assert s.name == "patrol-table-4.1"
    assert [v.id for v in s.vehicles] == ["uav0", "uav1"]
    assert s.mpc.weights.q3 == 2000
    assert s.puff_truth is not None and s.puff_truth.wind == (0.5, 0.0, 0.0)


@pytest.mark.parametrize(
    ("mutate", "field"),
    [
        (lambda d: d.update(colour="red"), "colour"),
        (lambda d: d["vehicles"][1].update(v_max=-1), "vehicles.1.v_max"),
        (lambda d: d["vehicles"][0].update(kind="blimp"), "vehicles.0"),
        (lambda d: d["vehicles"][1].update(start=[0, 0, 999]), "vehicles.1.start"),
        (lambda d: d["vehicles"][1].update(id="uav0"), "vehicles.1.id"),
        (lambda d: d["checkpoints"][0].update(priority="high"), "checkpoints.0.priority"),
        (lambda d: d["domain"].update(x=[5, -5]), "domain.x"),
        (lambda d: d["mpc"].update(horizon=0), "mpc.horizon"),
        (lambda d: d["design"].update(criterion="Z"), "design.criterion"),
        (lambda d: d["puff_truth"].update(wind=[0, 0, 1]), "puff_truth.wind"),
        (lambda d: d.pop("initial_estimate"), "initial_estimate"),
        (lambda d: d["sensor"].update(snr=float("nan")), "sensor.snr"),
    ],
)
def test_bad_field_is_named(mutate, field: str) -> None:
    doc = example()
    mutate(doc)
    with pytest.raises(ScenarioError) as info:
        parse_scenario(doc)
    assert field in str(info.value)


def test_fixed_wing_defaults_follow_table_3_1() -> None:
    doc = example()
    doc["vehicles"].append({"id": "fw0", "kind": "fixed_wing", "start": [0, 0, 20]})
    s = parse_scenario(doc)
    fw = s.vehicles[2]
    assert isinstance(fw, FixedWing)
    assert (fw.speed, fw.vz_max, fw.omega_max, fw.uz_max, fw.uomega_max) == (18, 2, 9, 0.16, 0.3)


def test_not_json() -> None:
    with pytest.raises(ScenarioError):
        parse_scenario("{not json")
