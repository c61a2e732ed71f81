"""The grade trail: a regrade is kept beside the overrides, with the grade it replaced.

``grade_overrides`` gets ``kind`` ("override", as every row so far, or "regrade") and a regrade's
``generation``; ``new_points`` may be null (a regrade's new grade, until its run posts it).

Revision ID: 0006
Revises: 0005
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0006"
down_revision = "0005"
branch_labels = None
depends_on = None


def upgrade() -> None:
    with op.batch_alter_table("grade_overrides") as batch:
        batch.add_column(sa.Column("kind", sa.String(16), nullable=False, server_default="override"))
        batch.add_column(sa.Column("generation", sa.Integer(), nullable=True))
        batch.alter_column("new_points", existing_type=sa.Float(), nullable=True)
        batch.create_check_constraint("ck_grade_overrides_kind", "kind IN ('override', 'regrade')")


def downgrade() -> None:
    # A regrade's row has no override to become: it goes, and the grade it posted stays in the submission.
    op.execute("DELETE FROM grade_overrides WHERE kind = 'regrade'")
    with op.batch_alter_table("grade_overrides") as batch:
        batch.drop_constraint("ck_grade_overrides_kind", type_="check")
        batch.alter_column("new_points", existing_type=sa.Float(), nullable=False)
        batch.drop_column("generation")
        batch.drop_column("kind")
