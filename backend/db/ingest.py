"""Batch inserts for what the agents publish, idempotent per (mission, vehicle, seq).

The Zenoh bridge collects messages and hands them over in batches. Each batch
is one ``INSERT ... ON CONFLICT (mission_id, vehicle_id, seq) DO NOTHING`` (as
executemany, which SQLAlchemy sends as multi-row VALUES), on SQLite and
PostgreSQL alike, so a message delivered twice (a retry, a back-fill after a
restart) is stored once. :func:`sequence_gaps` shows what is still missing.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from sqlalchemy import Connection, Table, func, select
from sqlalchemy.dialects import postgresql, sqlite
from sqlalchemy.orm import Session

from backend.models import STREAMS, Event

_CONFLICT_COLUMNS = ("mission_id", "vehicle_id", "seq")


def _table(stream: str) -> Table:
    if stream == "events":
        return Event.__table__  # type: ignore[return-value]
    try:
        return STREAMS[stream].__table__  # type: ignore[return-value]
    except KeyError:
        raise ValueError(
            f"unknown stream {stream!r}; one of {', '.join([*STREAMS, 'events'])}"
        ) from None


def insert_batch(
    db: Session | Connection, stream: str, rows: Sequence[Mapping[str, Any]]
) -> int:
    """Insert ``rows`` into ``stream``, skipping ones already stored.

    Args:
        db: a session or connection; the caller commits.
        stream: ``telemetry``, ``measurements``, ``estimates``, ``designs`` or
            ``events``.
        rows: column mappings, each with ``mission_id``, ``vehicle_id``,
            ``seq`` and ``t`` plus the stream's own columns (see
            :mod:`backend.models.data`). Unknown keys are an error.

    Returns:
        The number of rows actually inserted (duplicates are not counted).

    Raises:
        ValueError: unknown stream or column, or a row without the key columns.
    """
    if not rows:
        return 0
    table = _table(stream)
    columns = set(table.c.keys())
    for i, row in enumerate(rows):
        unknown = set(row) - columns
        if unknown:
            raise ValueError(f"{stream} row {i}: unknown column(s) {sorted(unknown)}")
        missing = [c for c in _CONFLICT_COLUMNS if row.get(c) is None]
        if missing and stream != "events":
            raise ValueError(f"{stream} row {i}: missing {missing}")
    dialect = db.get_bind().dialect.name if isinstance(db, Session) else db.dialect.name
    if dialect == "postgresql":
        stmt: Any = postgresql.insert(table).on_conflict_do_nothing(
            index_elements=list(_CONFLICT_COLUMNS)
        )
    elif dialect == "sqlite":
        stmt = sqlite.insert(table).on_conflict_do_nothing(index_elements=list(_CONFLICT_COLUMNS))
    else:  # pragma: no cover - Settings admits only the two
        raise ValueError(f"unsupported database dialect {dialect!r}")
    result = db.execute(stmt.returning(table.c.id), [dict(r) for r in rows])
    return len(result.all())


@dataclass(frozen=True)
class SequenceSummary:
    """Sequence numbers stored for one vehicle and stream.

    Attributes:
        count: rows stored.
        first: lowest sequence number, ``None`` if none stored.
        last: highest sequence number.
        gaps: missing inclusive ranges ``(from, to)`` between first and last.
    """

    count: int
    first: int | None
    last: int | None
    gaps: tuple[tuple[int, int], ...]

    @property
    def missing(self) -> int:
        return sum(b - a + 1 for a, b in self.gaps)


def sequence_gaps(
    db: Session | Connection, stream: str, mission_id: int, vehicle_id: str
) -> SequenceSummary:
    """Which sequence numbers of ``vehicle_id`` are missing in ``stream``."""
    table = _table(stream)
    where = (table.c.mission_id == mission_id, table.c.vehicle_id == vehicle_id)
    count, first, last = db.execute(
        # count(seq): the backend's own event rows (no seq) are not the vehicle's stream
        select(func.count(table.c.seq), func.min(table.c.seq), func.max(table.c.seq))
        .where(*where)
    ).one()
    if not count:
        return SequenceSummary(0, None, None, ())
    prev = func.lag(table.c.seq).over(order_by=table.c.seq).label("prev")
    inner = select(table.c.seq.label("seq"), prev).where(*where).subquery()
    gaps = db.execute(
        select(inner.c.prev + 1, inner.c.seq - 1)
        .where(inner.c.prev.is_not(None), inner.c.seq - inner.c.prev > 1)
        .order_by(inner.c.seq)
    ).all()
    return SequenceSummary(
        int(count), int(first), int(last), tuple((int(a), int(b)) for a, b in gaps)
    )
