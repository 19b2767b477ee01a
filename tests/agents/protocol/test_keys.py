from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

from agents.protocol.keys import KEYS, Kind, MissionKeys, check_id, qos


def test_every_design_key_is_built_under_the_mission_prefix() -> None:
    k = MissionKeys("m1")
    assert k.state("uav0") == "skyplume/m1/vehicle/uav0/state"
    assert k.measurement("uav0") == "skyplume/m1/vehicle/uav0/measurement"
    assert k.estimate("uav0") == "skyplume/m1/vehicle/uav0/estimate"
    assert k.waypoints("uav0") == "skyplume/m1/vehicle/uav0/waypoints"
    assert k.plan("uav0") == "skyplume/m1/vehicle/uav0/plan"
    assert k.penalties("uav0") == "skyplume/m1/vehicle/uav0/penalties"
    assert k.checkpoints() == "skyplume/m1/checkpoints"
    assert k.command() == "skyplume/m1/command"
    assert k.alive("uav0") == "skyplume/m1/alive/uav0"
    assert k.all_alive() == "skyplume/m1/alive/*"
    assert k.wildcard("state") == "skyplume/m1/vehicle/*/state"
    for name, spec in KEYS.items():
        key = k.key(name, "v1" if "{vid}" in spec.pattern else None)
        assert key.startswith("skyplume/m1/")
        assert "{" not in key


def test_vehicle_of_inverts_every_per_vehicle_key() -> None:
    k = MissionKeys("m1")
    for name, spec in KEYS.items():
        if "{vid}" in spec.pattern:
            assert k.vehicle_of(k.key(name, "uav-7"), name) == "uav-7"
            assert k.vehicle_of(k.key(name, "uav_3")) == "uav_3"
    with pytest.raises(ValueError, match="not a per-vehicle key"):
        k.vehicle_of("skyplume/other/vehicle/uav0/state")
    with pytest.raises(ValueError):
        k.vehicle_of("skyplume/m1/checkpoints")


@pytest.mark.parametrize("bad", ["", "a/b", "a*", "x" * 65, "a b", "$x"])
def test_bad_ids_are_rejected(bad: str) -> None:
    with pytest.raises(ValueError, match="A-Za-z0-9"):
        check_id(bad)
    with pytest.raises(ValueError):
        MissionKeys(bad)
    with pytest.raises(ValueError):
        MissionKeys("m").state(bad)


def test_vid_presence_is_checked() -> None:
    k = MissionKeys("m")
    with pytest.raises(ValueError, match="needs a vehicle id"):
        k.key("state")
    with pytest.raises(ValueError, match="takes no vehicle id"):
        k.key("command", "uav0")
    with pytest.raises(KeyError):
        k.key("nonsense")


def test_every_key_has_qos_and_lockstep_keys_block() -> None:
    for name, spec in KEYS.items():
        assert spec.rate and spec.publisher and spec.subscribers
        assert qos(name) is spec.qos
    # Losing a measurement, command or lockstep message would break the mission.
    for name in ("measurement", "command", "checkpoints", "cmd", "clock", "ack"):
        assert KEYS[name].qos.congestion.value == "block"
    assert KEYS["alive"].kind is Kind.LIVELINESS
    assert KEYS["history"].kind is Kind.QUERYABLE


def _string_literals(tree: ast.AST) -> list[str]:
    """String constants that are not docstrings."""
    docstrings = {
        id(node.body[0].value)
        for node in ast.walk(tree)
        if isinstance(node, ast.Module | ast.ClassDef | ast.FunctionDef | ast.AsyncFunctionDef)
        and node.body
        and isinstance(node.body[0], ast.Expr)
        and isinstance(node.body[0].value, ast.Constant)
    }
    return [
        n.value
        for n in ast.walk(tree)
        if isinstance(n, ast.Constant) and isinstance(n.value, str) and id(n) not in docstrings
    ]


def test_no_key_literal_outside_the_registry() -> None:
    """No other source file spells a skyplume key path in a string literal."""
    root = Path(__file__).resolve().parents[3]
    pattern = re.compile(r"skyplume/|(^|/)(vehicle|world|alive)/")
    offenders = []
    for sub in ("agents", "skyplume", "backend"):
        for path in (root / sub).rglob("*.py"):
            if path.name == "keys.py" and path.parent.name == "protocol":
                continue
            tree = ast.parse(path.read_text(encoding="utf-8"))
            if any(pattern.search(s) for s in _string_literals(tree)):
                offenders.append(str(path.relative_to(root)))
    assert offenders == []


def test_the_literal_check_can_fail() -> None:
    tree = ast.parse('"""doc skyplume/x"""\nKEY = "skyplume/m/vehicle/a/state"\n')
    assert _string_literals(tree) == ["skyplume/m/vehicle/a/state"]
