"""Objects get ``content_sha256``: the digest of what a mesh is, not of its last float bits.

``mesh_sha256`` hashes the PLY bytes, so a 1-ulp difference in one vertex (another CPU's SIMD or BLAS
path) changes it. ``content_sha256`` (see :mod:`ccfg.kg.catalog.fingerprint`) hashes the key, the
vertices rounded to a micrometre, the faces, the face part labels and the part names; the catalog
fingerprint is computed from it without re-reading every mesh. Nullable: rows written before this
revision have none until the catalog fingerprint fills it in.

Plain ``ADD COLUMN`` / ``DROP COLUMN`` on both dialects (SQLite >= 3.35 drops a plain column in
place): no table rebuild, so the downgrade keeps every row, constraint and index of ``objects``.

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
    """Add the nullable ``objects.content_sha256`` column (existing rows get NULL)."""
    op.add_column("objects", sa.Column("content_sha256", sa.String(64), nullable=True))


def downgrade() -> None:
    """Drop ``objects.content_sha256`` again."""
    op.drop_column("objects", "content_sha256")
