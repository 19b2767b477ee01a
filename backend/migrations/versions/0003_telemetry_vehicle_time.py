"""telemetry index by (mission, vehicle, time): one vehicle's states over a time range

Revision ID: 0003
Revises: 0002
Create Date: 2026-12-16 14:20:00
"""

from __future__ import annotations

from collections.abc import Sequence

from alembic import op

revision: str = "0003"
down_revision: str | None = "0002"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    with op.batch_alter_table("telemetry", schema=None) as batch_op:
        batch_op.create_index(
            "ix_telemetry_mission_vehicle_t", ["mission_id", "vehicle_id", "t", "id"], unique=False
        )


def downgrade() -> None:
    with op.batch_alter_table("telemetry", schema=None) as batch_op:
        batch_op.drop_index("ix_telemetry_mission_vehicle_t")
