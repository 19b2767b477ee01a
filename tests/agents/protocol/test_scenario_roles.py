"""Vehicle roles of the scenario document (communication bridge, docs/scenarios.md)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from agents.protocol.scenario import ScenarioError, parse_scenario

EXAMPLE = Path(__file__).with_name("design_example.json")


def doc_with_relay(**relay: Any) -> dict[str, Any]:
    d = json.loads(EXAMPLE.read_text())
    d["vehicles"].append({"id": "r", "kind": "quadrotor", "start": [0, 0, 10], **relay})
    return d


def test_old_documents_keep_their_meaning() -> None:
    s = parse_scenario(EXAMPLE.read_text())
    assert [(v.role, v.connect) for v in s.vehicles] == [("sensor", None), ("sensor", None)]
    # a stored (dumped) document parses back to the same scenario
    assert parse_scenario(s.model_dump(mode="json")) == s


def test_bridge_vehicle_parses() -> None:
    s = parse_scenario(doc_with_relay(role="bridge", connect=["uav0", "uav1"]))
    r = s.vehicles[-1]
    assert (r.role, r.connect) == ("bridge", ("uav0", "uav1"))


@pytest.mark.parametrize(
    ("relay", "field", "says"),
    [
        ({"role": "bridge"}, "vehicles.2.connect", "needs the two vehicle ids"),
        ({"connect": ["uav0", "uav1"]}, "vehicles.2.connect", "only a vehicle with role"),
        ({"role": "bridge", "connect": ["uav0", "nope"]}, "vehicles.2.connect.1", "unknown"),
        ({"role": "bridge", "connect": ["uav0", "r"]}, "vehicles.2.connect.1", "itself"),
        ({"role": "bridge", "connect": ["uav0", "uav0"]}, "vehicles.2.connect", "different"),
        ({"role": "bridge", "connect": ["uav0"]}, "vehicles.2.connect", ""),
        ({"role": "router"}, "vehicles.2.role", ""),
    ],
)
def test_bad_roles_name_the_field(relay: dict[str, Any], field: str, says: str) -> None:
    with pytest.raises(ScenarioError) as info:
        parse_scenario(doc_with_relay(**relay))
    assert field in str(info.value) and says in str(info.value)


def test_a_fixed_wing_cannot_be_a_bridge() -> None:
    d = json.loads(EXAMPLE.read_text())
    d["vehicles"].append({"id": "fw", "kind": "fixed_wing", "start": [0, 0, 50],
                          "role": "bridge", "connect": ["uav0", "uav1"]})
    with pytest.raises(ScenarioError, match=r"vehicles\.2\.role: a bridge must be a quadrotor"):
        parse_scenario(d)
