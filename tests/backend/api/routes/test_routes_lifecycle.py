"""Lifecycle: 501 without a supervisor; with one, the state machine."""

from __future__ import annotations

from typing import Any

import pytest
from fastapi.testclient import TestClient
from sqlalchemy.orm import Session

from agents.protocol.scenario import Scenario
from backend.core.ports import SupervisorError
from backend.crud.lifecycle import finish

Doc = dict[str, Any]
H = dict[str, str]


class RecordingSupervisor:
    """Stands in for the agent launcher (a later step): records what it was asked."""

    def __init__(self) -> None:
        self.calls: list[tuple[Any, ...]] = []
        self.fail = False

    def launch(self, mission_id: int, scenario: Scenario, *, speed: float | None,
               fast: bool) -> None:
        if self.fail:
            raise SupervisorError("agent uav0 exited with code 1")
        self.calls.append(("launch", mission_id, scenario.name, speed, fast))

    def command(self, mission_id: int, command: str) -> None:
        if self.fail:
            raise SupervisorError("no agents")
        self.calls.append((command, mission_id))


@pytest.fixture
def supervisor() -> RecordingSupervisor:
    return RecordingSupervisor()


@pytest.fixture
def sup_client(app_factory: Any, supervisor: RecordingSupervisor) -> Any:
    with TestClient(app_factory(supervisor=supervisor)) as c:
        yield c


def _post(c: TestClient, mission: Doc, action: str, op: H, **kw: Any) -> Any:
    return c.post(f"/api/missions/{mission['id']}/{action}", headers=op, **kw)


def test_without_supervisor_launch_is_501_and_nothing_changes(
    client: TestClient, op: H, mission: Doc
) -> None:
    r = _post(client, mission, "launch", op, json={"fast": True})
    assert r.status_code == 501
    assert "supervisor" in r.json()["detail"]
    got = client.get(f"/api/missions/{mission['id']}", headers=op).json()
    assert got["status"] == "draft" and got["started_at"] is None
    # commands that are invalid in the status say so first
    assert _post(client, mission, "pause", op).status_code == 409
    assert _post(client, mission, "stop", op).status_code == 409


def test_state_machine(
    sup_client: TestClient, op: H, mission: Doc, supervisor: RecordingSupervisor
) -> None:
    c, mid = sup_client, mission["id"]
    assert _post(c, mission, "resume", op).status_code == 409
    r = _post(c, mission, "launch", op, json={"speed": 2.0})
    assert r.status_code == 200, r.text
    assert r.json()["status"] == "running" and r.json()["started_at"] is not None
    assert _post(c, mission, "launch", op).status_code == 409
    assert _post(c, mission, "resume", op).status_code == 409
    assert _post(c, mission, "pause", op).json()["status"] == "paused"
    assert _post(c, mission, "pause", op).status_code == 409
    assert c.delete(f"/api/missions/{mid}", headers=op).status_code == 409
    assert _post(c, mission, "resume", op).json()["status"] == "running"
    assert _post(c, mission, "return-home", op).json()["status"] == "running"
    r = _post(c, mission, "stop", op)
    assert r.json()["status"] == "stopped" and r.json()["finished_at"] is not None
    for action in ("launch", "pause", "resume", "stop", "return-home"):
        assert _post(c, mission, action, op).status_code == 409, action
    assert supervisor.calls == [
        ("launch", mid, "table41-both", 2.0, False),
        ("pause", mid), ("resume", mid), ("return_home", mid), ("stop", mid)]
    kinds = [e["kind"] for e in c.get(f"/api/missions/{mid}/events", headers=op).json()["items"]]
    assert kinds == ["created", "launch", "pause", "resume", "return_home", "stop"]


def test_supervisor_failure_leaves_the_mission_unchanged(
    sup_client: TestClient, op: H, mission: Doc, supervisor: RecordingSupervisor
) -> None:
    supervisor.fail = True
    r = _post(sup_client, mission, "launch", op)
    assert r.status_code == 503
    assert "exited with code 1" in r.json()["detail"]
    got = sup_client.get(f"/api/missions/{mission['id']}", headers=op).json()
    assert got["status"] == "draft"
    events = sup_client.get(f"/api/missions/{mission['id']}/events",
                            params={"kind": "launch_failed"}, headers=op).json()["items"]
    assert len(events) == 1


def test_launch_body_is_validated(sup_client: TestClient, op: H, mission: Doc) -> None:
    r = _post(sup_client, mission, "launch", op, json={"speed": -1})
    assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["body", "speed"]
    assert _post(sup_client, mission, "launch", op, json={"warp": 1}).status_code == 422
    assert sup_client.post("/api/missions/55555/launch", headers=op).status_code == 404


def test_finish_is_for_running_missions(
    sup_client: TestClient, op: H, mission: Doc, db: Session
) -> None:
    from backend.crud.errors import ConflictError

    with pytest.raises(ConflictError):
        finish(db, mission["id"])
    _post(sup_client, mission, "launch", op)
    assert finish(db, mission["id"], failed=True, message="uav0 lost").status == "failed"
    got = sup_client.get(f"/api/missions/{mission['id']}", headers=op).json()
    assert got["status"] == "failed" and got["finished_at"] is not None
