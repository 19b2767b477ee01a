"""What the agents publish: telemetry, measurements, estimates, waypoint designs.

Every row carries the publishing vehicle and that vehicle's per-stream message
sequence number, unique per (mission, vehicle, sequence): a message delivered
twice is stored once (inserts use ON CONFLICT DO NOTHING, see
:mod:`backend.db.ingest`) and a missing sequence number is a visible gap.
``t`` is mission time in seconds (the agents' clock), ``received_at`` the
backend's wall clock.
"""

from __future__ import annotations

from datetime import datetime
from typing import Any

from sqlalchemy import (
    JSON,
    BigInteger,
    DateTime,
    Float,
    ForeignKey,
    Index,
    Integer,
    String,
    UniqueConstraint,
)
from sqlalchemy.orm import Mapped, declared_attr, mapped_column

from backend.models.base import Base, utcnow

# SQLite only auto-increments INTEGER PRIMARY KEY; PostgreSQL gets BIGINT.
BigId = BigInteger().with_variant(Integer(), "sqlite")


class _Stream(Base):
    __abstract__ = True

    # sort_order puts the common columns first in CREATE TABLE.
    id: Mapped[int] = mapped_column(BigId, primary_key=True, sort_order=-6)
    mission_id: Mapped[int] = mapped_column(
        ForeignKey("missions.id", ondelete="CASCADE"), sort_order=-5
    )
    vehicle_id: Mapped[str] = mapped_column(String(64), sort_order=-4)
    seq: Mapped[int] = mapped_column(BigInteger, sort_order=-3)
    t: Mapped[float] = mapped_column(Float, sort_order=-2)
    received_at: Mapped[datetime] = mapped_column(
        DateTime(timezone=True), default=utcnow, sort_order=-1
    )

    @declared_attr.directive
    @classmethod
    def __table_args__(cls) -> tuple[Any, ...]:
        name = cls.__tablename__
        args: tuple[Any, ...] = (
            UniqueConstraint("mission_id", "vehicle_id", "seq"),
            Index(f"ix_{name}_mission_t", "mission_id", "t", "id"),
        )
        if name == "telemetry":  # one vehicle's states over a time range (the console's plot)
            args += (Index("ix_telemetry_mission_vehicle_t",
                           "mission_id", "vehicle_id", "t", "id"),)
        return args


class Telemetry(_Stream):
    """Vehicle state: ENU position [m], velocity [m/s], mode, battery, link."""

    __tablename__ = "telemetry"

    x: Mapped[float] = mapped_column(Float)
    y: Mapped[float] = mapped_column(Float)
    z: Mapped[float] = mapped_column(Float)
    vx: Mapped[float] = mapped_column(Float, default=0.0)
    vy: Mapped[float] = mapped_column(Float, default=0.0)
    vz: Mapped[float] = mapped_column(Float, default=0.0)
    mode: Mapped[str | None] = mapped_column(String(32))
    battery: Mapped[float | None] = mapped_column(Float)
    #: Anything else the state message carries (link status, ...).
    extra: Mapped[dict[str, Any] | None] = mapped_column(JSON)


class Measurement(_Stream):
    """One concentration reading at ENU position [m], mission time ``t`` [s]."""

    __tablename__ = "measurements"

    x: Mapped[float] = mapped_column(Float)
    y: Mapped[float] = mapped_column(Float)
    z: Mapped[float] = mapped_column(Float)
    value: Mapped[float] = mapped_column(Float)
    sigma: Mapped[float | None] = mapped_column(Float)


class Estimate(_Stream):
    """A vehicle's release estimate: theta = (Q, Kx, x0, y0, z0, t0), covariance."""

    __tablename__ = "estimates"

    theta: Mapped[list[float]] = mapped_column(JSON)
    covariance: Mapped[list[list[float]] | None] = mapped_column(JSON)
    n_measurements: Mapped[int] = mapped_column(Integer, default=0)
    extra: Mapped[dict[str, Any] | None] = mapped_column(JSON)


class WaypointDesign(_Stream):
    """A designed waypoint sequence ``[[x, y, z, t], ...]`` (ENU m, mission s)."""

    __tablename__ = "waypoint_designs"

    waypoints: Mapped[list[list[float]]] = mapped_column(JSON)
    criterion: Mapped[str | None] = mapped_column(String(8))
    status: Mapped[str | None] = mapped_column(String(32))
    extra: Mapped[dict[str, Any] | None] = mapped_column(JSON)


class PenaltyReport(_Stream):
    """Checkpoint penalties p_c (eq. 4.4) as one agent knows them at mission time ``t``."""

    __tablename__ = "penalties"

    #: The checkpoint-set version the penalties refer to (the agent's acknowledgement).
    checkpoint_version: Mapped[int] = mapped_column(Integer)
    #: Checkpoint id -> penalty.
    penalties: Mapped[dict[str, float]] = mapped_column(JSON)
