"""CSRF tokens stored hashed; failed-login counters for the login rate limit.

A CSRF token was stored in plain text and cannot be hashed here (the key is
the server's secret, not the database's), so cookie logins made before this
revision end: those browsers log in again. Bearer tokens are untouched.

Revision ID: 0002
Revises: 0001
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0002"
down_revision = "0001"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.execute(sa.text("DELETE FROM auth_tokens WHERE kind = 'cookie'"))
    with op.batch_alter_table("auth_tokens") as batch:
        batch.drop_column("csrf_token")
        batch.add_column(sa.Column("csrf_hash", sa.String(64), nullable=True))
    op.create_table(
        "login_failures",
        sa.Column("key", sa.String(120), primary_key=True),
        sa.Column("window_start_s", sa.Float(), nullable=False),
        sa.Column("failures", sa.Integer(), nullable=False),
    )
    op.create_index("ix_login_failures_window_start_s", "login_failures", ["window_start_s"])


def downgrade() -> None:
    op.drop_table("login_failures")
    op.execute(sa.text("DELETE FROM auth_tokens WHERE kind = 'cookie'"))
    with op.batch_alter_table("auth_tokens") as batch:
        batch.drop_column("csrf_hash")
        batch.add_column(sa.Column("csrf_token", sa.String(64), nullable=True))
