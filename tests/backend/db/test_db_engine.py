"""Engine settings: SQLite WAL + foreign keys, PostgreSQL through psycopg 3."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from sqlalchemy import Engine, text

from backend.db.engine import create_db_engine, json_deserializer, json_serializer, normalize_url


def test_sqlite_file_gets_wal_and_foreign_keys(tmp_path: Path) -> None:
    path = tmp_path / "nested" / "dir" / "x.db"
    engine = create_db_engine(f"sqlite:///{path}")
    try:
        with engine.connect() as conn:
            assert conn.execute(text("PRAGMA journal_mode")).scalar() == "wal"
            assert conn.execute(text("PRAGMA foreign_keys")).scalar() == 1
            assert conn.execute(text("PRAGMA busy_timeout")).scalar() == 10_000
        assert path.exists()
    finally:
        engine.dispose()


def test_postgresql_url_uses_psycopg3() -> None:
    assert normalize_url("postgresql://u@h/db").drivername == "postgresql+psycopg"
    assert normalize_url("postgresql+psycopg://u@h/db").drivername == "postgresql+psycopg"
    assert normalize_url("sqlite:///x.db").drivername == "sqlite"


def test_both_databases_answer(engine: Engine) -> None:
    with engine.connect() as conn:
        assert conn.execute(text("SELECT 1")).scalar() == 1
    assert engine.dialect.name in ("sqlite", "postgresql")


def test_json_columns_hold_strict_json() -> None:
    doc = {"q": np.float64(1.5), "grid": np.arange(3), "n": np.int64(4), "bad": math.nan,
           "pair": (1, 2), 7: "int key"}
    assert json.loads(json_serializer(doc)) == {
        "q": 1.5, "grid": [0, 1, 2], "n": 4, "bad": None, "pair": [1, 2], "7": "int key"}
    with pytest.raises(TypeError, match="object"):
        json_serializer({"x": object()})
    assert json_deserializer('{"a": [1, 2.5, null]}') == {"a": [1, 2.5, None]}
    assert math.isnan(json_deserializer('{"a": NaN}')["a"])  # written by an older version


def test_json_round_trip_through_both_databases(engine: Engine) -> None:
    from sqlalchemy import JSON, Column, Integer, MetaData, Table, insert, select

    meta = MetaData()
    table = Table(f"json_rt_{engine.dialect.name}", meta, Column("id", Integer, primary_key=True),
                  Column("doc", JSON))
    meta.create_all(engine)
    try:
        with engine.begin() as conn:
            conn.execute(insert(table), [{"id": 1, "doc": {"v": np.float64(0.25), "l": [1]}}])
            assert conn.execute(select(table.c.doc)).scalar_one() == {"v": 0.25, "l": [1]}
    finally:
        meta.drop_all(engine)
