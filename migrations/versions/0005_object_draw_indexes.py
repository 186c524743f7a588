"""Indexes of the attach path's store draws, so that they stay bounded as the store grows.

The attach path (:func:`ccfg.kg.graph.attach.store_neighbours`) draws per category the newest known
objects added after training and, after them, catalog training objects in a seeded order. With
``ix_objects_draw_newest`` (category, split, id) the first is a backwards index range scan that stops
after ``m`` rows; with ``ix_objects_draw_source`` (category, split, source) the second reads a
category's catalog rows alone, however many objects were added (``ccfg bench scale``: at 100 000
objects the single sorted look-up it replaces cost 90 ms on SQLite, 60 ms on PostgreSQL).

Revision ID: 0005
Revises: 0004
"""

from __future__ import annotations

from alembic import op

revision = "0005"
down_revision = "0004"
branch_labels = None
depends_on = None


def upgrade() -> None:
    """Create the two indexes."""
    op.create_index("ix_objects_draw_newest", "objects", ["category_id", "split", "id"])
    op.create_index("ix_objects_draw_source", "objects", ["category_id", "split", "source"])


def downgrade() -> None:
    """Drop them."""
    op.drop_index("ix_objects_draw_source", table_name="objects")
    op.drop_index("ix_objects_draw_newest", table_name="objects")
