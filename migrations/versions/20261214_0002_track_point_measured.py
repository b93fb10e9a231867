"""Track points say whether the front was measured on the STmap (not extrapolated or bridged).

Revision ID: 0002
Revises: 0001
Create Date: 2026-12-14 05:30:00
"""

from __future__ import annotations

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0002"
down_revision: str | None = "0001"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    # nullable: points written before this revision do not know
    op.add_column("track_points", sa.Column("measured", sa.Boolean(), nullable=True))


def downgrade() -> None:
    op.drop_column("track_points", "measured")
