"""Alembic: the head revision builds exactly the models' schema, on both databases."""

from __future__ import annotations

from collections.abc import Callable

import pytest
from sqlalchemy import inspect

from backend.db import migrate
from backend.db.engine import create_db_engine
from backend.models import Base


@pytest.mark.parametrize("kind", ["sqlite", "postgresql"])
def test_upgrade_matches_models_and_downgrades(
    kind: str, new_database: Callable[[str], str]
) -> None:
    engine = create_db_engine(new_database(kind))
    try:
        assert migrate.current_revision(engine) is None
        migrate.upgrade(engine)
        assert migrate.current_revision(engine) == migrate.head_revision()
        tables = set(inspect(engine).get_table_names())
        assert set(Base.metadata.tables) <= tables
        # autogenerate against the migrated database finds nothing to do
        assert migrate.schema_diff(engine) == []
        migrate.upgrade(engine)  # idempotent
        migrate.downgrade(engine, "base")
        assert set(inspect(engine).get_table_names()) <= {"alembic_version"}
        migrate.upgrade(engine)
        assert migrate.schema_diff(engine) == []
    finally:
        engine.dispose()


def test_schema_diff_sees_a_missing_table(new_database: Callable[[str], str]) -> None:
    engine = create_db_engine(new_database("sqlite"))
    try:
        migrate.upgrade(engine)
        with engine.begin() as conn:
            conn.exec_driver_sql("DROP TABLE waypoint_designs")
        diff = migrate.schema_diff(engine)
        assert any(d[0] == "add_table" and d[1].name == "waypoint_designs" for d in diff)
    finally:
        engine.dispose()
