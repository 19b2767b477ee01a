"""Property-based API test: no request the OpenAPI schema allows (or breaks) gets a 500.

Schemathesis generates requests for every operation from the app's own
OpenAPI schema, in-process over ASGI, in positive (schema-valid) and negative
(schema-violating) mode, and runs its response checks: never a server error,
status codes / content types / headers / bodies as documented, schema-violating
input refused. Half of the positive cases aim at a real mission, so bodies
reach the handlers instead of stopping at a 404.
"""

from __future__ import annotations

from typing import Any

import pytest
import schemathesis
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.errors import Unsatisfiable
from schemathesis.checks import not_a_server_error
from schemathesis.generation import GenerationMode
from schemathesis.python import asgi
from schemathesis.specs.openapi.checks import positive_data_acceptance
from sqlalchemy import select
from sqlalchemy.orm import Session

from backend.models import Mission

MAX_EXAMPLES = 20
NEGATIVE_EXAMPLES = 10
# PostgreSQL repeats the schema-valid cases with a smaller budget: what differs
# there is storage (NUL bytes, integer ranges, text encoding), not validation.
POSTGRES_EXAMPLES = 10
# The scenario's cross-field rules (ordered domain bounds, starts inside the
# domain, unique ids) are not expressible in JSON Schema, so a schema-valid
# document can be rightly refused with a 422 naming the field.
EXCLUDED = [positive_data_acceptance]


@pytest.fixture
def asgi_app(app_factory: Any) -> Any:
    return app_factory()


@pytest.fixture
def asgi_client(asgi_app: Any) -> Any:
    """One in-process client for all cases (a new one per request costs a thread)."""
    with asgi.get_client(asgi_app) as client:
        yield client


@pytest.fixture
def api_schema(asgi_app: Any) -> Any:
    schema = schemathesis.openapi.from_asgi("/openapi.json", asgi_app)
    # Auth is fixed per request below; generating the security header would
    # only test that the fixed header overrides it.
    schema.config.generation.update(
        max_examples=MAX_EXAMPLES, deterministic=True, with_security_parameters=False
    )
    return schema


def _fuzz(
    operation: Any, mode: GenerationMode, headers: dict[str, str], db: Session,
    ensure_mission: Any, session: Any, max_examples: int,
) -> None:
    @given(case=operation.as_strategy(generation_mode=mode), data=st.data())
    @settings(max_examples=max_examples, deadline=None, database=None, derandomize=True,
              suppress_health_check=list(HealthCheck))
    def run(case: Any, data: Any) -> None:
        if mode.is_positive and "mission_id" in (case.path_parameters or {}):
            db.rollback()
            ids = list(db.scalars(select(Mission.id))) or [ensure_mission()]
            if data.draw(st.booleans()):
                # an index, not sampled_from(ids): ids change between replays
                index = data.draw(st.integers(min_value=0, max_value=10_000))
                case.path_parameters["mission_id"] = ids[index % len(ids)]
        response = case.call(headers=headers, session=session)
        excluded = list(EXCLUDED)
        if response.status_code == 501 and "no agent supervisor" in response.text:
            excluded.append(not_a_server_error)  # documented: no agent launcher yet
        case.validate_response(response, excluded_checks=excluded)

    run()


def test_no_server_errors(
    api_schema: Any, asgi_client: Any, op: dict[str, str], mission: dict[str, Any],
    db: Session, scenario_doc: dict[str, Any], client: Any,
) -> None:
    def ensure_mission() -> int:
        created: int = client.post("/api/missions", json=scenario_doc, headers=op).json()["id"]
        return created

    failures: list[str] = []
    operations = [r.ok() for r in api_schema.get_all_operations()]
    assert len(operations) >= 20
    # Negative (schema-violating) input is refused before any query, so it runs
    # on SQLite only; schema-valid input reaches the database and runs on both.
    if db.get_bind().dialect.name == "sqlite":
        budget = {GenerationMode.POSITIVE: MAX_EXAMPLES, GenerationMode.NEGATIVE: NEGATIVE_EXAMPLES}
    else:
        budget = {GenerationMode.POSITIVE: POSTGRES_EXAMPLES}
    for operation in operations:
        for mode, examples in budget.items():
            try:
                _fuzz(operation, mode, op, db, ensure_mission, asgi_client, examples)
            except Unsatisfiable:
                continue  # e.g. GET /api/health has nothing to make invalid
            except KeyboardInterrupt:
                raise
            except BaseException as exc:  # collect every operation's failures, then report
                failures.append(f"{operation.label} [{mode}]: {str(exc)[:1500]}")
    assert not failures, "\n\n".join(failures)
