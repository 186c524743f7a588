"""Initial schema: ontology, objects, similarity links, versioning, meta and checkpoints.

Closed vocabularies are strings with CHECK constraints (no native enums), so downgrading on
PostgreSQL leaves no types behind. Constraint names are spelled out (``op.f``: final, not
re-run through the naming convention) and equal those ``ccfg.kg.store.NAMING_CONVENTION`` gives.

Revision ID: 0001
Revises: (none)
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op
from sqlalchemy.dialects import postgresql

revision = "0001"
down_revision = None
branch_labels = None
depends_on = None

JSON = sa.JSON().with_variant(postgresql.JSONB(), "postgresql")
SIMILARITY_KINDS = ("shape", "layout", "grasp_type")
MAX_TOUCH_CODE = 65535

#: Tables in creation order; downgrade drops them in reverse.
TABLES = (
    "grasp_types", "similarity_groups", "categories", "part_templates", "memberships", "objects",
    "object_parts", "similarity_links", "kg_version", "kg_changes", "meta", "model_checkpoints",
)


def _pk(table: str, column: str = "id") -> sa.PrimaryKeyConstraint:
    return sa.PrimaryKeyConstraint(column, name=op.f(f"pk_{table}"))


def _timestamp(name: str) -> sa.Column:
    return sa.Column(name, sa.DateTime(timezone=True), nullable=False, server_default=sa.func.current_timestamp())


def _fk(table: str, column: str, target: str, ondelete: str, nullable: bool = False) -> sa.Column:
    referred = target.split(".")[0]
    fk = sa.ForeignKey(target, name=op.f(f"fk_{table}_{column}_{referred}"), ondelete=ondelete)
    return sa.Column(column, sa.Integer(), fk, nullable=nullable)


def _one_of(table: str, column: str, values: tuple[str, ...]) -> sa.CheckConstraint:
    return sa.CheckConstraint(f"{column} IN ({', '.join(repr(v) for v in values)})", name=op.f(f"ck_{table}_{column}"))


def _touch_code(table: str) -> sa.CheckConstraint:
    return sa.CheckConstraint(
        f"touch_code >= 0 AND touch_code <= {MAX_TOUCH_CODE}", name=op.f(f"ck_{table}_touch_code_range")
    )


def _index(table: str, *columns: str) -> None:
    op.create_index(op.f(f"ix_{table}_{'_'.join(columns)}"), table, list(columns))


def upgrade() -> None:
    """Create every table of the store and seed the knowledge-graph version row."""
    op.create_table(
        "grasp_types",
        sa.Column("id", sa.Integer()),
        _pk("grasp_types"),
        sa.Column("name", sa.String(64), nullable=False),
        sa.Column("opposition", sa.String(8), nullable=False),
        sa.Column("summary", sa.Text(), nullable=False),
        sa.Column("finger_groups", JSON, nullable=False),
        sa.UniqueConstraint("name", name=op.f("uq_grasp_types_name")),
        _one_of("grasp_types", "opposition", ("palm", "pad", "side")),
    )
    op.create_table(
        "similarity_groups",
        sa.Column("id", sa.Integer()),
        _pk("similarity_groups"),
        sa.Column("kind", sa.String(16), nullable=False),
        sa.Column("name", sa.String(64), nullable=False),
        sa.Column("description", sa.Text(), nullable=False),
        sa.UniqueConstraint("kind", "name", name=op.f("uq_similarity_groups_kind_name")),
        sa.UniqueConstraint("id", "kind", name=op.f("uq_similarity_groups_id_kind")),
        _one_of("similarity_groups", "kind", SIMILARITY_KINDS),
    )
    op.create_table(
        "categories",
        sa.Column("id", sa.Integer()),
        _pk("categories"),
        sa.Column("name", sa.String(64), nullable=False),
        sa.Column("parent", sa.String(64), nullable=False),
        sa.Column("split", sa.String(8), nullable=False),
        _fk("categories", "grasp_type_id", "grasp_types.id", "RESTRICT"),
        _fk("categories", "shape_group_id", "similarity_groups.id", "RESTRICT"),
        _fk("categories", "layout_group_id", "similarity_groups.id", "RESTRICT"),
        sa.Column("size_min_m", sa.Float(), nullable=False),
        sa.Column("size_max_m", sa.Float(), nullable=False),
        sa.Column("position", sa.Integer(), nullable=False),
        sa.UniqueConstraint("name", name=op.f("uq_categories_name")),
        _one_of("categories", "split", ("seen", "unseen")),
        sa.CheckConstraint("size_min_m > 0 AND size_min_m < size_max_m", name=op.f("ck_categories_size_range")),
    )
    for column in ("grasp_type_id", "shape_group_id", "layout_group_id"):
        _index("categories", column)
    op.create_table(
        "part_templates",
        sa.Column("id", sa.Integer()),
        _pk("part_templates"),
        _fk("part_templates", "category_id", "categories.id", "CASCADE"),
        sa.Column("name", sa.String(64), nullable=False),
        sa.Column("position", sa.Integer(), nullable=False),
        sa.Column("touch_code", sa.Integer(), nullable=False),
        sa.Column("required", sa.Boolean(), nullable=False),
        sa.UniqueConstraint("category_id", "name", name=op.f("uq_part_templates_category_id_name")),
        _touch_code("part_templates"),
    )
    op.create_table(
        "memberships",
        sa.Column("id", sa.Integer()),
        _pk("memberships"),
        _fk("memberships", "category_id", "categories.id", "CASCADE"),
        sa.Column("group_id", sa.Integer(), nullable=False),
        sa.Column("kind", sa.String(16), nullable=False),
        # exactly one group per kind per category; (group_id, kind) makes the kind match the group's
        sa.UniqueConstraint("category_id", "kind", name=op.f("uq_memberships_category_id_kind")),
        sa.ForeignKeyConstraint(
            ["group_id", "kind"], ["similarity_groups.id", "similarity_groups.kind"],
            name=op.f("fk_memberships_group_id_similarity_groups"), ondelete="RESTRICT",
        ),
        _one_of("memberships", "kind", SIMILARITY_KINDS),
    )
    _index("memberships", "group_id")
    op.create_table(
        "objects",
        sa.Column("id", sa.Integer()),
        _pk("objects"),
        sa.Column("key", sa.String(128), nullable=False),
        _fk("objects", "category_id", "categories.id", "RESTRICT"),
        sa.Column("source", sa.String(16), nullable=False),
        sa.Column("split", sa.String(8), nullable=False),
        sa.Column("mesh_path", sa.String(1024), nullable=False),
        sa.Column("mesh_sha256", sa.String(64), nullable=False),
        sa.Column("units", sa.String(4), nullable=False),
        sa.Column("generator_params", JSON, nullable=True),
        _timestamp("created_at"),
        sa.UniqueConstraint("key", name=op.f("uq_objects_key")),
        _one_of("objects", "source", ("catalog", "import", "upload", "scan")),
        _one_of("objects", "split", ("train", "test")),
        _one_of("objects", "units", ("m", "mm")),
    )
    _index("objects", "category_id")
    op.create_table(
        "object_parts",
        sa.Column("id", sa.Integer()),
        _pk("object_parts"),
        _fk("object_parts", "object_id", "objects.id", "CASCADE"),
        _fk("object_parts", "part_template_id", "part_templates.id", "RESTRICT"),
        sa.Column("touch_code", sa.Integer(), nullable=False),
        sa.Column("face_count", sa.Integer(), nullable=True),
        sa.Column("area_fraction", sa.Float(), nullable=True),
        sa.UniqueConstraint("object_id", "part_template_id", name=op.f("uq_object_parts_object_id_part_template_id")),
        _touch_code("object_parts"),
        sa.CheckConstraint("face_count IS NULL OR face_count >= 0", name=op.f("ck_object_parts_face_count")),
        sa.CheckConstraint(
            "area_fraction IS NULL OR (area_fraction >= 0 AND area_fraction <= 1)",
            name=op.f("ck_object_parts_area_fraction"),
        ),
    )
    _index("object_parts", "part_template_id")
    op.create_table(
        "similarity_links",
        sa.Column("id", sa.Integer()),
        _pk("similarity_links"),
        sa.Column("kind", sa.String(16), nullable=False),
        _fk("similarity_links", "object_a_id", "objects.id", "CASCADE", nullable=True),
        _fk("similarity_links", "object_b_id", "objects.id", "CASCADE", nullable=True),
        _fk("similarity_links", "category_a_id", "categories.id", "RESTRICT", nullable=True),
        _fk("similarity_links", "category_b_id", "categories.id", "RESTRICT", nullable=True),
        sa.Column("note", sa.Text(), nullable=False),
        _timestamp("created_at"),
        _one_of("similarity_links", "kind", SIMILARITY_KINDS),
        # exactly one of the two pairs is set
        sa.CheckConstraint(
            "(object_a_id IS NOT NULL AND object_b_id IS NOT NULL"
            " AND category_a_id IS NULL AND category_b_id IS NULL)"
            " OR (object_a_id IS NULL AND object_b_id IS NULL"
            " AND category_a_id IS NOT NULL AND category_b_id IS NOT NULL)",
            name=op.f("ck_similarity_links_one_pair"),
        ),
        sa.CheckConstraint(
            "object_a_id <> object_b_id AND category_a_id <> category_b_id",
            name=op.f("ck_similarity_links_distinct_ends"),
        ),
    )
    for column in ("object_a_id", "object_b_id", "category_a_id", "category_b_id"):
        _index("similarity_links", column)
    op.create_table(
        "kg_version",
        sa.Column("id", sa.Integer(), autoincrement=False),
        _pk("kg_version"),
        sa.Column("version", sa.Integer(), nullable=False),
        _timestamp("updated_at"),
        sa.CheckConstraint("id = 1", name=op.f("ck_kg_version_single_row")),
        sa.CheckConstraint("version >= 0", name=op.f("ck_kg_version_version")),
    )
    op.create_table(
        "kg_changes",
        sa.Column("id", sa.Integer()),
        _pk("kg_changes"),
        sa.Column("version", sa.Integer(), nullable=False),
        sa.Column("reason", sa.Text(), nullable=False),
        _timestamp("created_at"),
        sa.UniqueConstraint("version", name=op.f("uq_kg_changes_version")),
    )
    op.create_table(
        "meta",
        sa.Column("key", sa.String(128)),
        _pk("meta", "key"),
        sa.Column("value", JSON, nullable=False),
        _timestamp("updated_at"),
    )
    op.create_table(
        "model_checkpoints",
        sa.Column("id", sa.Integer()),
        _pk("model_checkpoints"),
        sa.Column("name", sa.String(128), nullable=False),
        sa.Column("version", sa.Integer(), nullable=False),
        sa.Column("sha256", sa.String(64), nullable=False),
        sa.Column("metrics", JSON, nullable=False),
        sa.Column("catalog_fingerprint", sa.String(64), nullable=True),
        sa.Column("path", sa.String(1024), nullable=False),
        _timestamp("created_at"),
        sa.UniqueConstraint("name", "version", name=op.f("uq_model_checkpoints_name_version")),
    )
    op.execute("INSERT INTO kg_version (id, version) VALUES (1, 0)")


def downgrade() -> None:
    """Drop every table (indexes and SERIAL sequences go with them)."""
    for table in reversed(TABLES):
        op.drop_table(table)
