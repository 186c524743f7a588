"""Cached auto-encoder features: ``object_embeddings`` (z and z' per object and checkpoint).

The touch-code transfer (``ccfg.models.transfer``) encodes every known object once per auto-encoder
checkpoint and keeps both vectors here, so an object added to the store joins the inference graphs
without retraining and without re-encoding on every request. One row per (checkpoint, object): the
unique key serves the batched look-ups of attach; ``object_id`` is indexed for the cascade on delete.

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

TABLE = "object_embeddings"


def upgrade() -> None:
    """Create ``object_embeddings``."""
    op.create_table(
        TABLE,
        sa.Column("id", sa.Integer()),
        sa.PrimaryKeyConstraint("id", name=op.f(f"pk_{TABLE}")),
        sa.Column("object_id", sa.Integer(),
                  sa.ForeignKey("objects.id", name=op.f(f"fk_{TABLE}_object_id_objects"), ondelete="CASCADE"),
                  nullable=False),
        sa.Column("checkpoint_sha256", sa.String(64), nullable=False),
        sa.Column("label_sha256", sa.String(64), nullable=False),
        sa.Column("dim", sa.Integer(), nullable=False),
        sa.Column("z", sa.LargeBinary(), nullable=False),
        sa.Column("z_prime", sa.LargeBinary(), nullable=False),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False, server_default=sa.func.current_timestamp()),
        sa.UniqueConstraint("checkpoint_sha256", "object_id", name=op.f(f"uq_{TABLE}_checkpoint_sha256_object_id")),
        sa.CheckConstraint("dim > 0", name=op.f(f"ck_{TABLE}_dim")),
    )
    op.create_index(op.f(f"ix_{TABLE}_object_id"), TABLE, ["object_id"])


def downgrade() -> None:
    """Drop ``object_embeddings`` (cached values only: nothing is lost that cannot be recomputed)."""
    op.drop_index(op.f(f"ix_{TABLE}_object_id"), table_name=TABLE)
    op.drop_table(TABLE)
