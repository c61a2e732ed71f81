"""Registered hardware rigs, their booked time slots, and a live session's hardware rig.

Revision ID: 0004
Revises: 0003
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0004"
down_revision = "0003"
branch_labels = None
depends_on = None

TZ = sa.DateTime(timezone=True)


def upgrade() -> None:
    op.create_table(
        "hardware_rigs",
        sa.Column("id", sa.Integer(), primary_key=True),
        sa.Column("name", sa.String(64), nullable=False),
        sa.Column("kind", sa.String(32), nullable=False),
        sa.Column("address", sa.String(300), nullable=False),
        sa.Column("course_id", sa.Integer(), sa.ForeignKey("courses.id", ondelete="CASCADE"), nullable=False),
        sa.Column("created_by", sa.Integer(), sa.ForeignKey("users.id", ondelete="SET NULL"), nullable=True),
        sa.Column("created_at", TZ, nullable=False),
        sa.UniqueConstraint("course_id", "name", name="uq_hardware_rigs_course_name"),
    )
    op.create_index("ix_hardware_rigs_course_id", "hardware_rigs", ["course_id"])
    op.create_table(
        "rig_bookings",
        sa.Column("id", sa.Integer(), primary_key=True),
        sa.Column("rig_id", sa.Integer(), sa.ForeignKey("hardware_rigs.id", ondelete="CASCADE"), nullable=False),
        sa.Column("user_id", sa.Integer(), sa.ForeignKey("users.id", ondelete="CASCADE"), nullable=False),
        sa.Column("starts_at", TZ, nullable=False),
        sa.Column("ends_at", TZ, nullable=False),
        sa.Column("booked_by", sa.Integer(), sa.ForeignKey("users.id", ondelete="SET NULL"), nullable=True),
        sa.Column("ended_at", TZ, nullable=True),
        sa.Column("created_at", TZ, nullable=False),
        sa.UniqueConstraint("rig_id", "starts_at", name="uq_rig_bookings_rig_slot"),
        sa.CheckConstraint("ends_at > starts_at", name="ck_rig_bookings_span"),
    )
    op.create_index("ix_rig_bookings_rig_ends", "rig_bookings", ["rig_id", "ends_at"])
    op.create_index("ix_rig_bookings_user_id", "rig_bookings", ["user_id"])
    with op.batch_alter_table("live_sessions") as batch:
        batch.add_column(sa.Column("hardware_id", sa.Integer(), nullable=True))
        batch.create_foreign_key("fk_live_sessions_hardware_id", "hardware_rigs", ["hardware_id"], ["id"],
                                 ondelete="SET NULL")


def downgrade() -> None:
    with op.batch_alter_table("live_sessions") as batch:
        batch.drop_constraint("fk_live_sessions_hardware_id", type_="foreignkey")
        batch.drop_column("hardware_id")
    op.drop_table("rig_bookings")
    op.drop_table("hardware_rigs")
