"""Lab sheets, their publications to courses, students' variants, submissions and grade overrides;
a live session may belong to a lab.

Revision ID: 0003
Revises: 0002
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0003"
down_revision = "0002"
branch_labels = None
depends_on = None

TZ = sa.DateTime(timezone=True)


def upgrade() -> None:
    op.create_table(
        "lab_sheets",
        sa.Column("id", sa.String(64), primary_key=True),
        sa.Column("version", sa.String(64), nullable=False),
        sa.Column("title", sa.String(200), nullable=False),
        sa.Column("rig", sa.String(32), nullable=False),
        sa.Column("source", sa.Text(), nullable=False),
        sa.Column("sha256", sa.String(64), nullable=False),
        sa.Column("builtin", sa.Boolean(), nullable=False),
        sa.Column("owner_id", sa.Integer(), sa.ForeignKey("users.id", ondelete="SET NULL"), nullable=True),
        sa.Column("created_at", TZ, nullable=False),
        sa.Column("updated_at", TZ, nullable=False),
    )
    op.create_table(
        "lab_publications",
        sa.Column("id", sa.Integer(), primary_key=True),
        sa.Column("lab_id", sa.String(64), sa.ForeignKey("lab_sheets.id", ondelete="CASCADE"), nullable=False),
        sa.Column("course_id", sa.Integer(), sa.ForeignKey("courses.id", ondelete="CASCADE"), nullable=False),
        sa.Column("deadline", TZ, nullable=True),
        sa.Column("published_at", TZ, nullable=False),
        sa.UniqueConstraint("lab_id", "course_id", name="uq_lab_publications_lab_course"),
    )
    op.create_index("ix_lab_publications_lab_id", "lab_publications", ["lab_id"])
    op.create_index("ix_lab_publications_course_id", "lab_publications", ["course_id"])
    op.create_table(
        "lab_variants",
        sa.Column("lab_id", sa.String(64), sa.ForeignKey("lab_sheets.id", ondelete="CASCADE"), primary_key=True),
        sa.Column("user_id", sa.Integer(), sa.ForeignKey("users.id", ondelete="CASCADE"), primary_key=True),
        sa.Column("values", sa.JSON(), nullable=False),
        sa.Column("seed", sa.String(24), nullable=False),
        sa.Column("created_at", TZ, nullable=False),
    )
    op.create_table(
        "submissions",
        sa.Column("id", sa.String(32), primary_key=True),
        sa.Column("lab_id", sa.String(64), sa.ForeignKey("lab_sheets.id", ondelete="CASCADE"), nullable=False),
        sa.Column("task_id", sa.String(64), nullable=False),
        sa.Column("user_id", sa.Integer(), sa.ForeignKey("users.id", ondelete="CASCADE"), nullable=False),
        sa.Column("course_id", sa.Integer(), sa.ForeignKey("courses.id"), nullable=True),
        sa.Column("attempt", sa.Integer(), nullable=False),
        sa.Column("idempotency_key", sa.String(200), nullable=True),
        sa.Column("answer", sa.JSON(), nullable=False),
        sa.Column("recording", sa.LargeBinary(), nullable=True),
        sa.Column("status", sa.String(16), nullable=False),
        sa.Column("score", sa.Float(), nullable=True),
        sa.Column("points", sa.Float(), nullable=True),
        sa.Column("max_points", sa.Float(), nullable=True),
        sa.Column("result", sa.JSON(), nullable=True),
        sa.Column("error", sa.Text(), nullable=True),
        sa.Column("error_kind", sa.String(16), nullable=True),
        sa.Column("sheet_version", sa.String(64), nullable=False),
        sa.Column("sheet_sha256", sa.String(64), nullable=False),
        sa.Column("variant", sa.JSON(), nullable=False),
        sa.Column("seeds", sa.JSON(), nullable=True),
        sa.Column("code_version", sa.String(100), nullable=True),
        sa.Column("created_at", TZ, nullable=False),
        sa.Column("started_at", TZ, nullable=True),
        sa.Column("graded_at", TZ, nullable=True),
        sa.Column("lease_until", TZ, nullable=True),
        sa.Column("worker", sa.String(100), nullable=True),
        sa.Column("runs", sa.Integer(), nullable=False),
        sa.Column("generation", sa.Integer(), nullable=False),
        sa.UniqueConstraint("user_id", "idempotency_key", name="uq_submissions_user_idempotency_key"),
        sa.UniqueConstraint("user_id", "lab_id", "task_id", "attempt", name="uq_submissions_attempt"),
        sa.CheckConstraint("status IN ('queued', 'running', 'graded', 'error')", name="ck_submissions_status"),
        sa.CheckConstraint("score IS NULL OR (score >= 0 AND score <= 1)", name="ck_submissions_score"),
    )
    op.create_index("ix_submissions_course_id", "submissions", ["course_id"])
    op.create_index("ix_submissions_status_created", "submissions", ["status", "created_at"])
    op.create_index("ix_submissions_user_lab_task", "submissions", ["user_id", "lab_id", "task_id"])
    op.create_table(
        "grade_overrides",
        sa.Column("id", sa.Integer(), primary_key=True),
        sa.Column("submission_id", sa.String(32), sa.ForeignKey("submissions.id", ondelete="CASCADE"),
                  nullable=False),
        sa.Column("instructor_id", sa.Integer(), sa.ForeignKey("users.id", ondelete="SET NULL"), nullable=True),
        sa.Column("old_points", sa.Float(), nullable=True),
        sa.Column("new_points", sa.Float(), nullable=False),
        sa.Column("reason", sa.Text(), nullable=False),
        sa.Column("created_at", TZ, nullable=False),
    )
    op.create_index("ix_grade_overrides_submission_id", "grade_overrides", ["submission_id"])
    with op.batch_alter_table("live_sessions") as batch:
        batch.add_column(sa.Column("lab_id", sa.String(64), nullable=True))


def downgrade() -> None:
    with op.batch_alter_table("live_sessions") as batch:
        batch.drop_column("lab_id")
    op.drop_table("grade_overrides")
    op.drop_table("submissions")
    op.drop_table("lab_variants")
    op.drop_table("lab_publications")
    op.drop_table("lab_sheets")
