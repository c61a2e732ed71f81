"""Members removed from a course: marked with the time, never deleted (their submissions and grades stay).

Revision ID: 0007
Revises: 0006
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0007"
down_revision = "0006"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.add_column("users", sa.Column("removed_at", sa.DateTime(timezone=True), nullable=True))


def downgrade() -> None:
    # Not a batch (copy, drop, rename) on SQLite: dropping ``users`` would cascade through every table that
    # refers to it, submissions and grades included. SQLite ≥ 3.35 and PostgreSQL drop a column in place.
    op.execute("ALTER TABLE users DROP COLUMN removed_at")
