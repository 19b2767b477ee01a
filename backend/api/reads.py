"""The hot read path: mission documents and data pages as pre-encoded JSON.

An operator console polls ``GET /api/missions/{id}`` and the data pages a few
times a second, so these endpoints skip the general machinery:

- one unit of blocking work per request (:func:`run_read`): the token check,
  the queries and the JSON encoding, on a Core :class:`~sqlalchemy.Connection`
  (no ORM session, no objects);
- JSON columns travel as the text the database holds and are spliced into the
  response (:class:`msgspec.Raw`), never parsed and re-serialized;
- the body is encoded once by msgspec and returned as a :class:`JsonBytes`
  response, so FastAPI does not validate it against the ``response_model``
  again (the model still documents the shape in OpenAPI, and the tests check
  the bodies against it).

Where the work runs: small SQLite reads (a mission, a page of up to
:data:`INLINE_MAX_ROWS` rows) are local, short (well under a millisecond) and
never wait for the ingest writer (WAL readers do not block), so they run on
the event loop itself -- on two cores a worker-thread hop per request costs
more (the GIL handoffs between the loop and the pool) than the query. Larger
pages, and every read of a database a network round trip away (PostgreSQL),
go to the thread pool: one hop per request.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar

import msgspec
from fastapi import Request
from fastapi.responses import Response
from sqlalchemy import Connection, Engine
from starlette.concurrency import run_in_threadpool

T = TypeVar("T")

_encoder = msgspec.json.Encoder()


class JsonBytes(Response):
    """A response whose body is already JSON."""

    media_type = "application/json"


def encode(document: Any) -> bytes:
    """JSON of ``document``; :class:`msgspec.Raw` values are spliced in as they are."""
    return _encoder.encode(document)


def engine_of(request: Request) -> Engine:
    engine: Engine = request.app.state.engine
    return engine


#: Pages of at most this many rows are read inline on SQLite; larger ones (tens of
#: milliseconds) go to the thread pool so they do not hold up the other requests.
INLINE_MAX_ROWS = 500


async def run_read(request: Request, work: Callable[[Connection], T], *,
                   small: bool = True) -> T:
    """Run ``work`` on a fresh connection: inline for small SQLite reads, else in the pool."""
    engine = engine_of(request)

    def call() -> T:
        with engine.connect() as conn:
            return work(conn)

    if small and engine.dialect.name == "sqlite":
        return call()
    return await run_in_threadpool(call)
