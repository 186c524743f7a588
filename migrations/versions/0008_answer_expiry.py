"""Grasp answers that expire: ``grasp_answers.size_bytes`` and ``expired_at``, and the index the sweep reads.

* ``size_bytes`` (nullable): the answer's size, its JSON text and its mesh file, measured by the sweep
  (:mod:`ccfg.service.workers.sweep`) after the insert; existing rows get ``NULL`` and are measured at the
  first sweep.
* ``expired_at`` (nullable): set when the answer expired (its time to live or the total cap); the row stays
  as a tombstone with its payload emptied, so that its id answers 410 rather than 404.
* ``ix_grasp_answers_expiry`` on ``(expired_at, created_at, size_bytes)``: what the sweep selects, read
  from the index alone.

Both columns are added in place (``ADD COLUMN``, no table rebuild) on both dialects. The downgrade deletes
the tombstones first (without ``expired_at`` they would read as answers without candidates), then drops
the index and the columns.

Revision ID: 0008
Revises: 0007
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0008"
down_revision = "0007"
branch_labels = None
depends_on = None

TABLE = "grasp_answers"
INDEX = "ix_grasp_answers_expiry"


def upgrade() -> None:
    """Add the two columns and the index."""
    op.add_column(TABLE, sa.Column("size_bytes", sa.BigInteger(), nullable=True))
    op.add_column(TABLE, sa.Column("expired_at", sa.DateTime(timezone=True), nullable=True))
    op.create_index(INDEX, TABLE, ["expired_at", "created_at", "size_bytes"])


def downgrade() -> None:
    """Delete the tombstones, drop the index and the columns."""
    op.execute(sa.text(f"DELETE FROM {TABLE} WHERE expired_at IS NOT NULL"))
    op.drop_index(INDEX, table_name=TABLE)
    op.drop_column(TABLE, "expired_at")
    op.drop_column(TABLE, "size_bytes")
