"""The service's tables: stored grasp answers, jobs, and where a category comes from.

* ``categories.origin``: ``ontology`` (the packaged file; ``ccfg ontology load`` / ``ccfg up`` keep these
  in line with it) or ``api`` (made by an admin through ``POST /v1/admin/categories``; the loader leaves
  them alone, so they survive a restart). Existing rows get ``ontology``. Added in place (``ADD COLUMN``
  with its ``CHECK``) on both dialects, so no table rebuild touches the rows other tables reference.
* ``grasp_answers``: each answer of ``POST /v1/grasps`` with its candidates (``GET /v1/grasps/{id}``,
  its scene and picture).
* ``jobs``: ``POST /v1/jobs``, with state, result or problem document; kept here so they survive restarts.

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

JSON = sa.JSON().with_variant(sa.dialects.postgresql.JSONB(), "postgresql")
ORIGIN_CHECK = "origin IN ('ontology', 'api')"


def _timestamp(name: str, nullable: bool = False) -> sa.Column:
    if nullable:
        return sa.Column(name, sa.DateTime(timezone=True), nullable=True)
    return sa.Column(name, sa.DateTime(timezone=True), nullable=False, server_default=sa.func.current_timestamp())


def upgrade() -> None:
    """Add ``categories.origin`` and create ``grasp_answers`` and ``jobs``."""
    if op.get_context().dialect.name == "sqlite":  # SQLite adds a column's CHECK only inline
        op.execute("ALTER TABLE categories ADD COLUMN origin VARCHAR(8) DEFAULT 'ontology' NOT NULL "
                   f"CONSTRAINT ck_categories_origin CHECK ({ORIGIN_CHECK})")
    else:
        op.add_column("categories", sa.Column("origin", sa.String(8), nullable=False, server_default="ontology"))
        op.create_check_constraint(op.f("ck_categories_origin"), "categories", ORIGIN_CHECK)
    op.create_table(
        "grasp_answers",
        sa.Column("id", sa.String(32)),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_grasp_answers")),
        sa.Column("kg_version", sa.Integer(), nullable=False),
        sa.Column("subject", JSON, nullable=False),
        sa.Column("grasps", JSON, nullable=False),
        sa.Column("timings", JSON, nullable=False),
        _timestamp("created_at"),
    )
    op.create_table(
        "jobs",
        sa.Column("id", sa.String(32)),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_jobs")),
        sa.Column("kind", sa.String(16), nullable=False),
        sa.Column("state", sa.String(8), nullable=False),
        sa.Column("request", JSON, nullable=False),
        sa.Column("result", JSON, nullable=True),
        sa.Column("problem", JSON, nullable=True),
        sa.Column("attempts", sa.Integer(), nullable=False),
        _timestamp("created_at"),
        _timestamp("started_at", nullable=True),
        _timestamp("finished_at", nullable=True),
        sa.CheckConstraint("kind IN ('grasps', 'touch_codes')", name=op.f("ck_jobs_kind")),
        sa.CheckConstraint("state IN ('queued', 'running', 'done', 'failed')", name=op.f("ck_jobs_state")),
    )
    op.create_index(op.f("ix_jobs_state"), "jobs", ["state"])


def downgrade() -> None:
    """Drop ``jobs`` and ``grasp_answers`` (their answers are lost) and ``categories.origin``.

    Refused while categories made through the API exist: without ``origin`` the ontology loader would
    take them for removed ones.
    """
    bind = op.get_bind()
    n = bind.execute(sa.text("SELECT count(*) FROM categories WHERE origin = 'api'")).scalar()
    if n:
        raise RuntimeError(f"{n} categories were made through the API: delete them before downgrading below 0004")
    op.drop_index(op.f("ix_jobs_state"), table_name="jobs")
    op.drop_table("jobs")
    op.drop_table("grasp_answers")
    if op.get_context().dialect.name != "sqlite":
        op.drop_constraint(op.f("ck_categories_origin"), "categories", type_="check")
    op.drop_column("categories", "origin")
