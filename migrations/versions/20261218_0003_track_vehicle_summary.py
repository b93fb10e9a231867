"""Tracks carry their vehicle summary: entry and exit times on the scanline, travel time, speeds.

The same values as ``vehicles.csv`` of ``simt process`` (``pipeline.vehicles``), computed by the
worker and served by ``GET /api/v1/vehicles``.

Revision ID: 0003
Revises: 0002
Create Date: 2026-12-18 11:45:00
"""

from __future__ import annotations

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0003"
down_revision: str | None = "0002"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

#: nullable: tracks stored before this revision have none of them
COLUMNS = (
    "entry_time_s",
    "exit_time_s",
    "travel_time_s",
    "progress_px",
    "measured_frac",
    "distance_m",
    "max_speed_mps",
)


def upgrade() -> None:
    for name in COLUMNS:
        op.add_column("tracks", sa.Column(name, sa.Float(), nullable=True))


def downgrade() -> None:
    for name in reversed(COLUMNS):
        op.drop_column("tracks", name)
