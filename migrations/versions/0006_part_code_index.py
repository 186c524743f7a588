"""An index of the parts' touch codes, so that the codebook of known codes is read by a loose index scan.

:meth:`ccfg.models.transfer.codebook.Codebook.from_store` walks the distinct codes through
``ix_object_parts_touch_code`` (one probe per code) instead of ``SELECT DISTINCT`` over every stored
part, which the predictor re-reads after each change of the knowledge graph.

Revision ID: 0006
Revises: 0005
"""

from __future__ import annotations

from alembic import op

revision = "0006"
down_revision = "0005"
branch_labels = None
depends_on = None


def upgrade() -> None:
    """Create the index."""
    op.create_index("ix_object_parts_touch_code", "object_parts", ["touch_code"])


def downgrade() -> None:
    """Drop it."""
    op.drop_index("ix_object_parts_touch_code", table_name="object_parts")
