"""The skyplume mission service: REST API, persistence and (later) the Zenoh bridge.

Layout (full-stack-fastapi-template style):

- ``core/``      settings, security (tokens), ports (the seams the bridge and the
  agent supervisor plug into)
- ``db/``        engine/session factory, migrations runner, batch ingest helpers
- ``models/``    SQLAlchemy 2 typed ORM tables
- ``schemas/``   pydantic Create/Update/Public models of the REST API
- ``crud/``      database operations used by the routes, the CLI and the bridge
- ``api/``       FastAPI routers (``api/routes/<resource>.py``) and ``deps.py``
- ``migrations/`` Alembic environment and revisions
"""
