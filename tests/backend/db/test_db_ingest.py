"""Batch ingest: duplicates stored once, gaps visible, on SQLite and PostgreSQL."""

from __future__ import annotations

from datetime import UTC, datetime, timedelta
from typing import Any

import pytest
from sqlalchemy import func, select
from sqlalchemy.exc import DataError, IntegrityError
from sqlalchemy.orm import Session

from agents.protocol.scenario import parse_scenario
from backend.crud.missions import create_mission
from backend.db.ingest import insert_batch, sequence_gaps
from backend.models import Event, Measurement, Telemetry


@pytest.fixture
def mission_id(db: Session, scenario_doc: dict[str, Any]) -> int:
    return create_mission(db, parse_scenario(scenario_doc), actor="test").id


def _state(mission_id: int, vid: str, seq: int) -> dict[str, Any]:
    return {"mission_id": mission_id, "vehicle_id": vid, "seq": seq, "t": seq * 0.1,
            "x": float(seq), "y": 2.0, "z": 10.0, "vx": 1.0, "vy": 0.0, "vz": 0.0,
            "mode": "auto", "battery": 0.9, "extra": {"link": {"uav1": True}}}


def test_duplicates_are_stored_once(db: Session, mission_id: int) -> None:
    rows = [_state(mission_id, "uav0", s) for s in range(100)]
    assert insert_batch(db, "telemetry", rows) == 100
    # the same batch again plus 10 new ones, with some repeated inside the batch
    again = rows[50:] + [_state(mission_id, "uav0", s) for s in range(100, 110)] + rows[:5]
    assert insert_batch(db, "telemetry", again) == 10
    db.commit()
    count = db.scalar(select(func.count()).select_from(Telemetry))
    assert count == 110
    stored = db.scalars(select(Telemetry).where(Telemetry.seq == 42)).one()
    assert (stored.x, stored.mode, stored.extra) == (42.0, "auto", {"link": {"uav1": True}})


def test_same_sequence_of_another_vehicle_is_not_a_duplicate(db: Session, mission_id: int) -> None:
    n = insert_batch(db, "telemetry", [_state(mission_id, v, 0) for v in ("uav0", "uav1")])
    assert n == 2


def test_gaps_are_visible(db: Session, mission_id: int) -> None:
    seqs = [0, 1, 2, 5, 6, 9, 10, 11, 20]
    insert_batch(db, "telemetry", [_state(mission_id, "uav0", s) for s in seqs])
    insert_batch(db, "telemetry", [_state(mission_id, "uav1", s) for s in range(5)])
    db.commit()
    gaps = sequence_gaps(db, "telemetry", mission_id, "uav0")
    assert (gaps.count, gaps.first, gaps.last) == (9, 0, 20)
    assert gaps.gaps == ((3, 4), (7, 8), (12, 19))
    assert gaps.missing == 12
    assert sequence_gaps(db, "telemetry", mission_id, "uav1").gaps == ()
    empty = sequence_gaps(db, "telemetry", mission_id, "nobody")
    assert (empty.count, empty.first, empty.gaps) == (0, None, ())
    # back-filling the holes closes them
    insert_batch(db, "telemetry", [_state(mission_id, "uav0", s) for s in range(21)])
    assert sequence_gaps(db, "telemetry", mission_id, "uav0").gaps == ()


def test_every_stream_takes_batches(db: Session, mission_id: int) -> None:
    base = {"mission_id": mission_id, "vehicle_id": "uav0", "t": 1.0}
    assert insert_batch(db, "measurements", [
        {**base, "seq": 1, "x": 1.0, "y": 2.0, "z": 3.0, "value": 0.5, "sigma": 0.01}]) == 1
    assert insert_batch(db, "estimates", [
        {**base, "seq": 1, "theta": [1000, 12, 2, 5, 0, -100], "n_measurements": 3}]) == 1
    assert insert_batch(db, "designs", [
        {**base, "seq": 1, "waypoints": [[1, 2, 3, 4]], "criterion": "D"}]) == 1
    assert insert_batch(db, "events", [
        {**base, "seq": 1, "kind": "solver_fallback", "message": "mpc infeasible"}]) == 1
    assert insert_batch(db, "events", [
        {**base, "seq": 1, "kind": "solver_fallback", "message": "mpc infeasible"}]) == 0
    db.commit()
    assert db.scalar(select(func.count()).select_from(Measurement)) == 1
    assert db.scalar(select(func.count()).select_from(Event)) == 2  # + "created"


def test_backend_events_without_sequence_never_conflict(db: Session, mission_id: int) -> None:
    row = {"mission_id": mission_id, "kind": "fault", "message": "x"}
    assert insert_batch(db, "events", [row, row]) == 2


def test_bad_rows_are_rejected(db: Session, mission_id: int) -> None:
    with pytest.raises(ValueError, match="unknown column"):
        insert_batch(db, "telemetry", [{**_state(mission_id, "uav0", 1), "speed": 3}])
    with pytest.raises(ValueError, match="missing"):
        insert_batch(db, "telemetry", [{**_state(mission_id, "uav0", 1), "seq": None}])
    with pytest.raises(ValueError, match="unknown stream"):
        insert_batch(db, "states", [_state(mission_id, "uav0", 1)])
    assert insert_batch(db, "telemetry", []) == 0


def test_rows_go_with_their_mission(db: Session, mission_id: int) -> None:
    from backend.crud.missions import delete_mission

    insert_batch(db, "telemetry", [_state(mission_id, "uav0", s) for s in range(3)])
    db.commit()
    delete_mission(db, mission_id)
    assert db.scalar(select(func.count()).select_from(Telemetry)) == 0


def test_defaults_are_filled_and_rows_of_different_shapes_go_together(
    db: Session, mission_id: int
) -> None:
    before = datetime.now(UTC)
    full = _state(mission_id, "uav0", 1)
    bare = {"mission_id": mission_id, "vehicle_id": "uav0", "seq": 2, "t": 0.2,
            "x": 1.0, "y": 2.0, "z": 3.0}
    assert insert_batch(db, "telemetry", [full, bare, {**bare, "seq": 3}]) == 3
    db.commit()
    rows = {r.seq: r for r in db.scalars(select(Telemetry))}
    assert (rows[2].vx, rows[2].vy, rows[2].vz, rows[2].mode, rows[2].extra) == (
        0.0, 0.0, 0.0, None, None)
    assert rows[1].vx == 1.0 and rows[1].extra == {"link": {"uav1": True}}
    for r in rows.values():
        received = r.received_at.replace(tzinfo=UTC) if r.received_at.tzinfo is None \
            else r.received_at
        assert received >= before - timedelta(seconds=1)


def test_several_batches_in_one_transaction(db: Session, mission_id: int) -> None:
    # PostgreSQL stages each batch in a temporary table: the second must not see the first
    assert insert_batch(db, "telemetry", [_state(mission_id, "uav0", s) for s in range(5)]) == 5
    assert insert_batch(db, "telemetry", [_state(mission_id, "uav1", s) for s in range(3)]) == 3
    assert insert_batch(db, "telemetry", [_state(mission_id, "uav0", s) for s in range(6)]) == 1
    db.commit()
    assert insert_batch(db, "telemetry", [_state(mission_id, "uav1", s) for s in range(4)]) == 1
    db.commit()
    assert db.scalar(select(func.count()).select_from(Telemetry)) == 10


def test_a_refused_batch_raises_sqlalchemy_errors(db: Session, mission_id: int) -> None:
    with pytest.raises(IntegrityError):  # no such mission (foreign key)
        insert_batch(db, "telemetry", [_state(mission_id + 1000, "uav0", 1)])
    db.rollback()
    if db.get_bind().dialect.name == "postgresql":  # SQLite has no length limit
        with pytest.raises(DataError):  # refused by COPY into the staging table
            insert_batch(db, "telemetry", [_state(mission_id, "u" * 100, 1)])
        db.rollback()
    assert insert_batch(db, "telemetry", [_state(mission_id, "uav0", 1)]) == 1  # still usable
    db.commit()
