"""Similarity links stored with ordered ends, unique per (kind, a, b), so a duplicate cannot be stored twice.

A link is symmetric: (a, b) and (b, a) say the same. The upgrade swaps the ends of every row whose
``a`` is above its ``b``, removes the duplicates this leaves (the oldest row, lowest id, stays), then adds
``ck_similarity_links_ordered_ends`` (``a < b`` on either pair) and the unique keys
``uq_similarity_links_kind_object_a_id_object_b_id`` and ``uq_similarity_links_kind_category_a_id_category_b_id``
(the pair not used by a row is ``NULL`` there, which never collides). Parallel duplicates then fail on the
unique key, and :func:`ccfg.kg.store.edits.add_link` answers them with a conflict. On SQLite the
constraints come by a batch rebuild of ``similarity_links`` (no other table references it); the
downgrade drops them and leaves the rows as they are (ordered).

Revision ID: 0007
Revises: 0006
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0007"
down_revision = "0006"
branch_labels = None
depends_on = None

TABLE = "similarity_links"
ORDERED = "object_a_id < object_b_id AND category_a_id < category_b_id"
UNIQUE_KEYS = {
    "uq_similarity_links_kind_object_a_id_object_b_id": ["kind", "object_a_id", "object_b_id"],
    "uq_similarity_links_kind_category_a_id_category_b_id": ["kind", "category_a_id", "category_b_id"],
}


def _order_and_dedupe() -> None:
    """Swap reversed ends (SET reads the old values on both dialects), then keep the oldest of each link."""
    for a, b in (("object_a_id", "object_b_id"), ("category_a_id", "category_b_id")):
        op.execute(f"UPDATE {TABLE} SET {a} = {b}, {b} = {a} WHERE {a} > {b}")
    op.execute(
        f"DELETE FROM {TABLE} WHERE id NOT IN (SELECT keep FROM (SELECT MIN(id) AS keep FROM {TABLE}"
        " GROUP BY kind, object_a_id, object_b_id, category_a_id, category_b_id) AS oldest)"
    )


def upgrade() -> None:
    """Order the ends, remove duplicates, add the CHECK and the two unique keys."""
    _order_and_dedupe()
    with op.batch_alter_table(TABLE) as batch:
        batch.create_check_constraint(op.f("ck_similarity_links_ordered_ends"), sa.text(ORDERED))
        for name, columns in UNIQUE_KEYS.items():
            batch.create_unique_constraint(op.f(name), columns)


def downgrade() -> None:
    """Drop the unique keys and the CHECK (rows stay ordered)."""
    with op.batch_alter_table(TABLE) as batch:
        for name in UNIQUE_KEYS:
            batch.drop_constraint(op.f(name), type_="unique")
        batch.drop_constraint(op.f("ck_similarity_links_ordered_ends"), type_="check")
