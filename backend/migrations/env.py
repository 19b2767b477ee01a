"""Alembic environment: the models' metadata and the service's DATABASE_URL.

A caller may pass an open connection in ``config.attributes["connection"]``
(what :func:`backend.db.migrate.upgrade` does); otherwise the URL comes from the
``sqlalchemy.url`` option or, when unset, from :class:`backend.core.config.Settings`.
"""

from __future__ import annotations

from alembic import context
from sqlalchemy import Connection

from backend.core.config import Settings
from backend.db.engine import create_db_engine
from backend.models import Base

config = context.config
target_metadata = Base.metadata


def _configure(connection: Connection) -> None:
    context.configure(
        connection=connection,
        target_metadata=target_metadata,
        # SQLite cannot ALTER most things: recreate tables in batch mode.
        render_as_batch=connection.dialect.name == "sqlite",
        compare_type=True,
    )


def run_offline() -> None:
    url = config.get_main_option("sqlalchemy.url") or Settings().database_url
    context.configure(url=url, target_metadata=target_metadata, literal_binds=True)
    with context.begin_transaction():
        context.run_migrations()


def run_online() -> None:
    connection = config.attributes.get("connection")
    if connection is not None:
        _configure(connection)
        with context.begin_transaction():
            context.run_migrations()
        return
    url = config.get_main_option("sqlalchemy.url") or Settings().database_url
    engine = create_db_engine(url)
    try:
        with engine.connect() as conn:
            _configure(conn)
            with context.begin_transaction():
                context.run_migrations()
    finally:
        engine.dispose()


if context.is_offline_mode():
    run_offline()
else:
    run_online()
