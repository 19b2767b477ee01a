"""Reading the agents' streams and events with filters and keyset pagination."""

from __future__ import annotations

from collections.abc import Sequence
from datetime import datetime
from typing import Any

from sqlalchemy import and_, or_, select
from sqlalchemy.orm import Session

from backend.crud.errors import InvalidError
from backend.models import STREAMS, Event, Mission
from backend.schemas.common import CursorError, decode_cursor, encode_cursor


def mission_exists(db: Session, mission_id: int) -> bool:
    """Whether the mission exists (one indexed lookup, nothing loaded)."""
    return db.scalar(select(Mission.id).where(Mission.id == mission_id)) is not None


def query_stream(
    db: Session,
    stream: str,
    mission_id: int,
    *,
    vehicles: Sequence[str] = (),
    t_min: float | None = None,
    t_max: float | None = None,
    cursor: str | None = None,
    limit: int = 1000,
) -> tuple[list[Any], str | None]:
    """Rows of one stream in mission-time order (ties by id).

    Args:
        stream: ``telemetry``, ``measurements``, ``estimates`` or ``designs``.
        vehicles: only these vehicles (all when empty).
        t_min, t_max: inclusive mission-time range [s].
        cursor: ``next_cursor`` of the previous page.
        limit: page size.

    Returns:
        The rows (column name -> value) and the cursor of the next page (None on
        the last one).

    Raises:
        InvalidError: a malformed cursor or an empty time range.
    """
    model = STREAMS[stream]
    query = select(model).where(model.mission_id == mission_id)
    if vehicles:
        query = query.where(model.vehicle_id.in_(list(vehicles)))
    if t_min is not None and t_max is not None and t_min > t_max:
        raise InvalidError("t_min: must not exceed t_max", loc=("query", "t_min"))
    if t_min is not None:
        query = query.where(model.t >= t_min)
    if t_max is not None:
        query = query.where(model.t <= t_max)
    if cursor is not None:
        try:
            ct, cid = decode_cursor(cursor, kinds=(float, int))
        except CursorError as exc:
            raise InvalidError(str(exc), loc=("query", "cursor")) from None
        query = query.where(or_(model.t > ct, and_(model.t == ct, model.id > cid)))
    # Core rows (column mappings), not ORM objects: pages are read-only and this is
    # the hot path of every console poll.
    table = model.__table__
    query = query.with_only_columns(*table.c)
    rows = [dict(r) for r in db.execute(query.order_by(model.t, model.id).limit(limit + 1))
            .mappings()]
    if len(rows) > limit:
        last = rows[limit - 1]
        return rows[:limit], encode_cursor(last["t"], last["id"])
    return rows, None


def query_events(
    db: Session,
    mission_id: int,
    *,
    kinds: Sequence[str] = (),
    vehicles: Sequence[str] = (),
    since: datetime | None = None,
    until: datetime | None = None,
    cursor: str | None = None,
    limit: int = 1000,
) -> tuple[list[Event], str | None]:
    """Events in the order they were recorded, filtered by kind, vehicle and wall time.

    ``since``/``until`` are inclusive UTC datetimes.
    """
    query = select(Event).where(Event.mission_id == mission_id)
    if kinds:
        query = query.where(Event.kind.in_(list(kinds)))
    if vehicles:
        query = query.where(Event.vehicle_id.in_(list(vehicles)))
    if since is not None and until is not None and since > until:
        raise InvalidError("since: must not be after until", loc=("query", "since"))
    if since is not None:
        query = query.where(Event.at >= since)
    if until is not None:
        query = query.where(Event.at <= until)
    if cursor is not None:
        try:
            (cid,) = decode_cursor(cursor, kinds=(int,))
        except CursorError as exc:
            raise InvalidError(str(exc), loc=("query", "cursor")) from None
        query = query.where(Event.id > cid)
    rows = list(db.scalars(query.order_by(Event.id).limit(limit + 1)))
    if len(rows) > limit:
        return rows[:limit], encode_cursor(rows[limit - 1].id)
    return rows, None
