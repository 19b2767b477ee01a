"""Fixtures for the mission-service tests: real SQLite and real PostgreSQL.

Database fixtures are parametrized over both backends. PostgreSQL is the local
server at ``SKYPLUME_TEST_POSTGRES`` (default ``postgresql://postgres@127.0.0.1:5432``,
trust auth); each test session creates its own ``skyplume_test_<random>``
database and drops it afterwards. When the server is unreachable the
PostgreSQL cases are skipped, except under ``CI`` where they fail.
"""

from __future__ import annotations

import json
import os
import secrets
import warnings
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import psycopg
import pytest
from fastapi.testclient import TestClient
from sqlalchemy import Engine, text
from sqlalchemy.engine import make_url

from backend.core.config import Settings
from backend.core.ports import InMemoryEditPublisher
from backend.core.security import Role
from backend.crud.tokens import create_token
from backend.db import migrate
from backend.db.engine import create_db_engine, make_session_factory
from backend.main import create_app
from backend.models import Base

warnings.filterwarnings("ignore", message=".*httpx2.*")

REPO = Path(__file__).resolve().parents[2]
DEMO_SCENARIO = REPO / "scenarios" / "table41_both.json"
PG_SERVER = os.environ.get("SKYPLUME_TEST_POSTGRES", "postgresql://postgres@127.0.0.1:5432")

_pg_state: dict[str, Any] = {}


def postgres_reachable() -> bool:
    if "ok" not in _pg_state:
        url = make_url(PG_SERVER)
        try:
            with psycopg.connect(
                host=url.host, port=url.port or 5432, user=url.username or "postgres",
                dbname="postgres", connect_timeout=3,
            ):
                _pg_state["ok"] = True
        except psycopg.OperationalError as exc:
            _pg_state["ok"] = False
            _pg_state["why"] = str(exc).strip().splitlines()[0]
    return bool(_pg_state["ok"])


def require_postgres() -> None:
    if postgres_reachable():
        return
    message = f"PostgreSQL at {PG_SERVER} unreachable: {_pg_state.get('why')}"
    if os.environ.get("CI"):
        pytest.fail(message + " (CI is set: PostgreSQL tests must run)")
    pytest.skip(message)


def _admin() -> psycopg.Connection[Any]:
    url = make_url(PG_SERVER)
    return psycopg.connect(
        host=url.host, port=url.port or 5432, user=url.username or "postgres",
        dbname="postgres", autocommit=True, connect_timeout=5,
    )


def create_database(kind: str, tmp_dir: Path) -> str:
    """A new empty database of ``kind`` (``sqlite`` / ``postgresql``); returns its URL."""
    name = f"skyplume_test_{secrets.token_hex(6)}"
    if kind == "sqlite":
        return f"sqlite:///{tmp_dir / (name + '.db')}"
    require_postgres()
    with _admin() as conn:
        conn.execute(f'CREATE DATABASE "{name}"')
    return str(make_url(PG_SERVER).set(drivername="postgresql+psycopg", database=name))


def drop_database(url: str) -> None:
    parsed = make_url(url)
    if parsed.get_backend_name() != "postgresql":
        return
    with _admin() as conn:
        conn.execute(f'DROP DATABASE IF EXISTS "{parsed.database}" WITH (FORCE)')


@pytest.fixture
def new_database(tmp_path: Path) -> Iterator[Callable[[str], str]]:
    """Factory for extra empty databases, dropped after the test."""
    made: list[str] = []

    def make(kind: str) -> str:
        url = create_database(kind, tmp_path)
        made.append(url)
        return url

    yield make
    for url in made:
        drop_database(url)


@pytest.fixture(scope="session", params=["sqlite", "postgresql"])
def db_url(
    request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory
) -> Iterator[str]:
    """A migrated database of each kind, one per test session (and xdist worker)."""
    url = create_database(request.param, tmp_path_factory.mktemp("db"))
    engine = create_db_engine(url)
    try:
        migrate.upgrade(engine)
    finally:
        engine.dispose()
    yield url
    drop_database(url)


@pytest.fixture(scope="session")
def _session_engine(db_url: str) -> Iterator[Engine]:
    engine = create_db_engine(db_url)
    yield engine
    engine.dispose()


def _truncate(engine: Engine) -> None:
    tables = [t.name for t in reversed(Base.metadata.sorted_tables)]
    # DELETE is much faster than TRUNCATE on PostgreSQL for a few rows; ids
    # keep counting up there, so tests never assume particular ids.
    with engine.begin() as conn:
        for name in tables:
            conn.execute(text(f"DELETE FROM {name}"))


@pytest.fixture
def engine(_session_engine: Engine) -> Engine:
    """The session's database, emptied before each test."""
    _truncate(_session_engine)
    return _session_engine


@pytest.fixture
def db(engine: Engine) -> Iterator[Any]:
    with make_session_factory(engine)() as session:
        yield session


@pytest.fixture
def settings(db_url: str) -> Settings:
    return Settings(database_url=db_url, migrate_on_start=False, environment="development")


@pytest.fixture
def publisher() -> InMemoryEditPublisher:
    return InMemoryEditPublisher()


@pytest.fixture
def app_factory(
    engine: Engine, settings: Settings, publisher: InMemoryEditPublisher
) -> Callable[..., Any]:
    def make(**overrides: Any) -> Any:
        app_settings = overrides.pop("settings", settings)
        kwargs: dict[str, Any] = {"engine": engine, "publisher": publisher, **overrides}
        return create_app(app_settings, **kwargs)

    return make


@pytest.fixture
def client(app_factory: Callable[..., Any]) -> Iterator[TestClient]:
    with TestClient(app_factory()) as c:
        yield c


def _token(engine: Engine, role: Role) -> str:
    with make_session_factory(engine)() as session:
        return create_token(session, role=role, name=f"test-{role}")[1]


@pytest.fixture
def operator_token(engine: Engine) -> str:
    return _token(engine, Role.operator)


@pytest.fixture
def viewer_token(engine: Engine) -> str:
    return _token(engine, Role.viewer)


@pytest.fixture
def op(operator_token: str) -> dict[str, str]:
    """Headers of an operator."""
    return {"Authorization": f"Bearer {operator_token}"}


@pytest.fixture
def viewer(viewer_token: str) -> dict[str, str]:
    return {"Authorization": f"Bearer {viewer_token}"}


@pytest.fixture
def scenario_doc() -> dict[str, Any]:
    """The Table 4.1 scenario document (a fresh copy each test)."""
    doc: dict[str, Any] = json.loads(DEMO_SCENARIO.read_text())
    return doc


@pytest.fixture
def mission(client: TestClient, op: dict[str, str], scenario_doc: dict[str, Any]) -> dict[str, Any]:
    """A draft mission created through the API."""
    response = client.post("/api/missions", json=scenario_doc, headers=op)
    assert response.status_code == 201, response.text
    created: dict[str, Any] = response.json()
    return created
