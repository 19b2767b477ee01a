"""Bearer tokens: viewer reads, operator writes; 401 / 403; revocation; CORS."""

from __future__ import annotations

from typing import Any

import pytest
from fastapi.testclient import TestClient
from sqlalchemy import select
from sqlalchemy.orm import Session

from backend.core.config import Settings
from backend.core.security import hash_token
from backend.crud.tokens import list_tokens, revoke_token
from backend.models import ApiToken

Doc = dict[str, Any]
H = dict[str, str]

WRITES = [
    ("post", "/api/missions", True),
    ("put", "/api/missions/{id}", True),
    ("delete", "/api/missions/{id}", False),
    ("post", "/api/missions/{id}/clone", False),
    ("post", "/api/missions/{id}/checkpoints", True),
    ("patch", "/api/missions/{id}/checkpoints/cp0", True),
    ("delete", "/api/missions/{id}/checkpoints/cp0", False),
    ("post", "/api/missions/{id}/launch", False),
    ("post", "/api/missions/{id}/stop", False),
]
READS = ["/api/missions", "/api/missions/{id}", "/api/missions/{id}/checkpoints",
         "/api/missions/{id}/telemetry", "/api/missions/{id}/events",
         "/api/missions/{id}/measurements.csv"]


def _call(c: TestClient, method: str, path: str, body: bool, doc: Doc, headers: H) -> Any:
    kwargs: dict[str, Any] = {"headers": headers}
    if body:
        kwargs["json"] = doc
    return c.request(method, path, **kwargs)


@pytest.mark.parametrize(("method", "path", "body"), WRITES)
def test_writes_need_an_operator(
    client: TestClient, viewer: H, mission: Doc, scenario_doc: Doc,
    method: str, path: str, body: bool,
) -> None:
    url = path.format(id=mission["id"])
    r = _call(client, method, url, body, scenario_doc, {})
    assert r.status_code == 401 and r.headers["www-authenticate"] == "Bearer"
    r = _call(client, method, url, body, scenario_doc, {"Authorization": "Bearer skp_wrong"})
    assert r.status_code == 401
    r = _call(client, method, url, body, scenario_doc, viewer)
    assert r.status_code == 403 and "operator" in r.json()["detail"]
    # an invalid body does not tell an anonymous caller anything either
    r = _call(client, method, url, body, {"junk": 1}, {})
    assert r.status_code == 401


def test_reads_need_a_token_by_default(client: TestClient, viewer: H, mission: Doc) -> None:
    for path in READS:
        url = path.format(id=mission["id"])
        assert client.get(url).status_code == 401, url
        assert client.get(url, headers=viewer).status_code == 200, url
    assert client.get("/api/health").json()["status"] == "ok"
    assert client.get("/openapi.json").status_code == 200
    assert client.get("/docs").status_code == 200


def test_open_reads_when_configured(app_factory: Any, settings: Settings, mission: Doc) -> None:
    open_reads = settings.model_copy(update={"read_requires_token": False})
    with TestClient(app_factory(settings=open_reads)) as c:
        assert c.get(f"/api/missions/{mission['id']}").status_code == 200
        assert c.delete(f"/api/missions/{mission['id']}").status_code == 401


def test_tokens_are_stored_hashed_and_can_be_revoked(
    client: TestClient, operator_token: str, op: H, db: Session
) -> None:
    rows = list_tokens(db)
    assert all(operator_token not in (r.token_hash, r.name) for r in rows)
    row = db.scalars(select(ApiToken).where(ApiToken.token_hash == hash_token(operator_token)))
    token = row.one()
    assert client.get("/api/missions", headers=op).status_code == 200
    revoke_token(db, token.id)
    assert client.get("/api/missions", headers=op).status_code == 401


def test_bootstrap_token(app_factory: Any, settings: Settings, scenario_doc: Doc) -> None:
    secret = "s3cr3t-bootstrap-token-123456"
    boot = settings.model_copy(update={"bootstrap_token": secret})
    with TestClient(app_factory(settings=boot)) as c:
        r = c.post("/api/missions", json=scenario_doc,
                   headers={"Authorization": f"Bearer {secret}"})
        assert r.status_code == 201
        history = c.get(f"/api/missions/{r.json()['id']}/checkpoints/cp0/history",
                        headers={"Authorization": f"Bearer {secret}"}).json()
        assert history[0]["actor"] == "bootstrap"


def test_cors(app_factory: Any, settings: Settings, client: TestClient) -> None:
    preflight = {"Origin": "http://console.example", "Access-Control-Request-Method": "POST"}
    assert "access-control-allow-origin" not in client.options("/api/missions",
                                                               headers=preflight).headers
    cors = settings.model_copy(update={"cors_origins": ["http://console.example"]})
    with TestClient(app_factory(settings=cors)) as c:
        r = c.options("/api/missions", headers=preflight)
        assert r.headers["access-control-allow-origin"] == "http://console.example"
        r = c.options("/api/missions", headers={**preflight, "Origin": "http://evil.example"})
        assert "access-control-allow-origin" not in r.headers
