"""Keyed variants: each publication's variant salt (part of every student's keyed draw, renewed by a
redraw), and the publication a recorded variant was drawn for.

A database from before this revision recorded variants drawn from the sheets' committed seeds; each
publication gets a fresh salt here, so every variant is drawn again, from the server's key, on its
next use. Upgrade between course offerings: a regrade of an earlier submission uses the new draw.

Revision ID: 0005
Revises: 0004
"""

from __future__ import annotations

import secrets

import sqlalchemy as sa
from alembic import op

revision = "0005"
down_revision = "0004"
branch_labels = None
depends_on = None


def upgrade() -> None:
    with op.batch_alter_table("lab_publications") as batch:
        batch.add_column(sa.Column("variant_salt", sa.String(24), nullable=True))
    conn = op.get_bind()
    pubs = sa.table("lab_publications", sa.column("id", sa.Integer()), sa.column("variant_salt", sa.String(24)))
    for (pub_id,) in conn.execute(sa.select(pubs.c.id)).all():
        conn.execute(pubs.update().where(pubs.c.id == pub_id).values(variant_salt=secrets.token_hex(8)))
    with op.batch_alter_table("lab_publications") as batch:
        batch.alter_column("variant_salt", existing_type=sa.String(24), nullable=False)
    with op.batch_alter_table("lab_variants") as batch:
        batch.add_column(sa.Column("publication_id", sa.Integer(), nullable=True))
        batch.create_foreign_key("fk_lab_variants_publication_id", "lab_publications", ["publication_id"], ["id"],
                                 ondelete="SET NULL")
        batch.create_index("ix_lab_variants_publication_id", ["publication_id"])


def downgrade() -> None:
    with op.batch_alter_table("lab_variants") as batch:
        batch.drop_index("ix_lab_variants_publication_id")
        batch.drop_constraint("fk_lab_variants_publication_id", type_="foreignkey")
        batch.drop_column("publication_id")
    with op.batch_alter_table("lab_publications") as batch:
        batch.drop_column("variant_salt")
