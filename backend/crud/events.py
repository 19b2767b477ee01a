"""Recording mission events from the backend side."""

from __future__ import annotations

from typing import Any

from sqlalchemy.orm import Session

from backend.models import Event, EventKind


def record_event(
    db: Session,
    mission_id: int,
    kind: EventKind | str,
    *,
    message: str = "",
    actor: str | None = None,
    data: dict[str, Any] | None = None,
    vehicle_id: str | None = None,
    t: float | None = None,
) -> Event:
    """Add an event row to the session (the caller commits)."""
    event = Event(
        mission_id=mission_id,
        kind=str(kind),
        message=message[:2000],
        actor=actor,
        data=data,
        vehicle_id=vehicle_id,
        t=t,
    )
    db.add(event)
    return event
