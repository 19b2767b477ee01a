"""Engine and session factory, migrations, batch ingest helpers."""

from backend.db.engine import create_db_engine, make_session_factory

__all__ = ["create_db_engine", "make_session_factory"]
