"""Database engines for SQLite (WAL, foreign keys) and PostgreSQL (psycopg 3)."""

from __future__ import annotations

import json
import logging
from pathlib import Path
from typing import Any

import msgspec
from sqlalchemy import Engine, create_engine, event
from sqlalchemy.engine import URL, make_url
from sqlalchemy.orm import Session, sessionmaker

logger = logging.getLogger(__name__)

#: SQLite waits this long for a competing writer before "database is locked" [ms].
SQLITE_BUSY_TIMEOUT_MS = 10_000


def normalize_url(url: str | URL) -> URL:
    """Pin the driver: ``postgresql://`` means psycopg 3 here, not psycopg2."""
    parsed = make_url(url)
    if parsed.get_backend_name() == "postgresql" and parsed.drivername == "postgresql":
        parsed = parsed.set(drivername="postgresql+psycopg")
    return parsed


def _enc_hook(value: Any) -> Any:
    # numpy scalars and arrays (result documents); json.dumps took float64 as a float
    tolist = getattr(value, "tolist", None)
    if callable(tolist):
        return tolist()
    raise TypeError(f"Object of type {type(value).__name__} is not JSON serializable")


_json_encoder = msgspec.json.Encoder(enc_hook=_enc_hook)
_json_decoder = msgspec.json.Decoder()


def json_serializer(value: Any) -> str:
    """JSON columns' text: strict JSON (a non-finite float becomes ``null``), by msgspec."""
    return _json_encoder.encode(value).decode()


def json_deserializer(text: str | bytes) -> Any:
    """Parse a JSON column; text an older writer left with ``NaN`` is still read."""
    try:
        return _json_decoder.decode(text)
    except msgspec.DecodeError:
        return json.loads(text)


def _sqlite_pragmas(dbapi_connection: Any, _record: Any) -> None:
    cursor = dbapi_connection.cursor()
    try:
        cursor.execute("PRAGMA foreign_keys=ON")
        cursor.execute(f"PRAGMA busy_timeout={SQLITE_BUSY_TIMEOUT_MS}")
        cursor.execute("PRAGMA journal_mode=WAL")
        # WAL + NORMAL is durable against application crashes (not power loss).
        cursor.execute("PRAGMA synchronous=NORMAL")
    finally:
        cursor.close()


def create_db_engine(url: str | URL, **kwargs: Any) -> Engine:
    """An engine for ``url`` with the service's connection settings.

    SQLite: the parent folder of the file is created, each connection gets
    ``foreign_keys=ON``, WAL journal, ``synchronous=NORMAL`` and a busy timeout;
    connections may be used from the server's worker threads.
    PostgreSQL: psycopg 3, pre-ping so a restarted server is survived.
    JSON columns are written and read with msgspec (:func:`json_serializer`).
    """
    parsed = normalize_url(url)
    kwargs.setdefault("json_serializer", json_serializer)
    kwargs.setdefault("json_deserializer", json_deserializer)
    if parsed.get_backend_name() == "sqlite":
        database = parsed.database or ""
        if database and database != ":memory:" and not database.startswith("file:"):
            Path(database).parent.mkdir(parents=True, exist_ok=True)
        connect_args = dict(kwargs.pop("connect_args", {}))
        connect_args.setdefault("check_same_thread", False)
        engine = create_engine(parsed, connect_args=connect_args, **kwargs)
        event.listen(engine, "connect", _sqlite_pragmas)
        return engine
    kwargs.setdefault("pool_pre_ping", True)
    return create_engine(parsed, **kwargs)


def make_session_factory(engine: Engine) -> sessionmaker[Session]:
    """Sessions that keep loaded attributes after commit (responses read them)."""
    return sessionmaker(bind=engine, expire_on_commit=False)
