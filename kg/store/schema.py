"""The SQL store of the knowledge graph: typed SQLAlchemy 2 declarative models.

The schema itself is created by the hand-written Alembic migrations in ``migrations/versions``;
these models mirror it (``tests/kg/test_migrations.py`` checks they agree). Closed vocabularies
are ``String`` columns with ``CHECK`` constraints, never native enums, and JSON columns use
:data:`JSONType` (``JSONB`` on PostgreSQL, ``JSON`` text elsewhere).
"""

from __future__ import annotations

from datetime import UTC, datetime
from typing import Any

import sqlalchemy as sa
from sqlalchemy import ForeignKey, MetaData, func, select, update
from sqlalchemy.dialects import postgresql
from sqlalchemy.orm import DeclarativeBase, Mapped, Session, mapped_column, relationship

from ccfg.kg.touch_code import MAX_CODE

__all__ = [
    "JSONType",
    "SPLITS",
    "OPPOSITIONS",
    "SIMILARITY_KINDS",
    "OBJECT_SOURCES",
    "OBJECT_SPLITS",
    "UNITS",
    "VERSION_ROW_ID",
    "NAMING_CONVENTION",
    "utcnow",
    "one_of",
    "UTCDateTime",
    "Base",
    "GraspType",
    "SimilarityGroup",
    "Category",
    "PartTemplate",
    "Membership",
    "Object",
    "ObjectPart",
    "SimilarityLink",
    "KgVersion",
    "KgChange",
    "Meta",
    "ModelCheckpoint",
    "ObjectEmbedding",
    "CATEGORY_ORIGINS",
    "JOB_KINDS",
    "JOB_STATES",
    "GraspAnswer",
    "Job",
    "current_version",
    "bump_version",
    "get_meta",
    "set_meta",
]

#: JSON that works on SQLite and PostgreSQL (``JSONB`` there, so values compare and index).
JSONType = sa.JSON().with_variant(postgresql.JSONB(), "postgresql")

SPLITS = ("seen", "unseen")
OPPOSITIONS = ("palm", "pad", "side")
SIMILARITY_KINDS = ("shape", "layout", "grasp_type")
OBJECT_SOURCES = ("catalog", "import", "upload", "scan")
OBJECT_SPLITS = ("train", "test")
UNITS = ("m", "mm")
#: Where a category comes from: the packaged ontology file, or an admin through the API (migration 0004).
CATEGORY_ORIGINS = ("ontology", "api")
JOB_KINDS = ("grasps", "touch_codes")
JOB_STATES = ("queued", "running", "done", "failed")
#: The single row id of :class:`KgVersion`.
VERSION_ROW_ID = 1

NAMING_CONVENTION = {
    "ix": "ix_%(table_name)s_%(column_0_N_name)s",
    "uq": "uq_%(table_name)s_%(column_0_N_name)s",
    "ck": "ck_%(table_name)s_%(constraint_name)s",
    "fk": "fk_%(table_name)s_%(column_0_name)s_%(referred_table_name)s",
    "pk": "pk_%(table_name)s",
}


def utcnow() -> datetime:
    """The current time, timezone-aware, in UTC."""
    return datetime.now(UTC)


def one_of(column: str, values: tuple[str, ...]) -> str:
    """SQL text of a ``CHECK`` that ``column`` holds one of ``values``."""
    return f"{column} IN ({', '.join(repr(v) for v in values)})"


class UTCDateTime(sa.TypeDecorator[datetime]):
    """A timezone-aware UTC timestamp on every backend (SQLite stores it naive, in UTC)."""

    impl = sa.DateTime(timezone=True)
    cache_ok = True

    def process_bind_param(self, value: datetime | None, dialect: sa.Dialect) -> datetime | None:
        if value is None:
            return None
        if value.tzinfo is None:
            raise ValueError(f"naive datetime {value!r}: pass a timezone-aware one")
        value = value.astimezone(UTC)
        return value.replace(tzinfo=None) if dialect.name == "sqlite" else value

    def process_result_value(self, value: datetime | None, dialect: sa.Dialect) -> datetime | None:
        if value is None:
            return None
        return value.replace(tzinfo=UTC) if value.tzinfo is None else value.astimezone(UTC)


def _timestamp() -> Mapped[datetime]:
    return mapped_column(UTCDateTime, default=utcnow, server_default=func.current_timestamp())


def _touch_code_check(column: str = "touch_code") -> sa.CheckConstraint:
    return sa.CheckConstraint(f"{column} >= 0 AND {column} <= {MAX_CODE}", name="touch_code_range")


class Base(DeclarativeBase):
    """Declarative base; constraint names follow :data:`NAMING_CONVENTION`."""

    metadata = MetaData(naming_convention=NAMING_CONVENTION)
    type_annotation_map = {dict[str, Any]: JSONType, list[Any]: JSONType, datetime: UTCDateTime}


# ------------------------------------------------------------------------------------ ontology


class GraspType(Base):
    """A functional grasp type; ``finger_groups`` is a list of ``{"fingers": [...], "action": ...}``."""

    __tablename__ = "grasp_types"
    __table_args__ = (sa.CheckConstraint(one_of("opposition", OPPOSITIONS), name="opposition"),)

    id: Mapped[int] = mapped_column(primary_key=True)
    name: Mapped[str] = mapped_column(sa.String(64), unique=True)
    opposition: Mapped[str] = mapped_column(sa.String(8))
    summary: Mapped[str] = mapped_column(sa.Text)
    finger_groups: Mapped[list[Any]]


class SimilarityGroup(Base):
    """A group of one similarity partition (``kind`` is shape, layout or grasp_type)."""

    __tablename__ = "similarity_groups"
    __table_args__ = (
        sa.UniqueConstraint("kind", "name"),
        sa.UniqueConstraint("id", "kind"),  # target of the memberships' (group_id, kind) key
        sa.CheckConstraint(one_of("kind", SIMILARITY_KINDS), name="kind"),
    )

    id: Mapped[int] = mapped_column(primary_key=True)
    kind: Mapped[str] = mapped_column(sa.String(16))
    name: Mapped[str] = mapped_column(sa.String(64))
    description: Mapped[str] = mapped_column(sa.Text)


class Category(Base):
    """An object category. ``position`` is its order in the ontology file.

    ``shape_group``/``layout_group`` repeat, for direct joins, what :class:`Membership` holds
    (the loader writes both); memberships are the partition every similarity query uses.
    ``origin`` says who made it: the ontology file (the loader keeps those in line with the file) or an
    admin through the API (the loader leaves those alone).
    """

    __tablename__ = "categories"
    __table_args__ = (
        sa.CheckConstraint(one_of("split", SPLITS), name="split"),
        sa.CheckConstraint("size_min_m > 0 AND size_min_m < size_max_m", name="size_range"),
        sa.CheckConstraint(one_of("origin", CATEGORY_ORIGINS), name="origin"),
    )

    id: Mapped[int] = mapped_column(primary_key=True)
    name: Mapped[str] = mapped_column(sa.String(64), unique=True)
    parent: Mapped[str] = mapped_column(sa.String(64))
    split: Mapped[str] = mapped_column(sa.String(8))
    grasp_type_id: Mapped[int] = mapped_column(ForeignKey("grasp_types.id", ondelete="RESTRICT"), index=True)
    shape_group_id: Mapped[int] = mapped_column(ForeignKey("similarity_groups.id", ondelete="RESTRICT"), index=True)
    layout_group_id: Mapped[int] = mapped_column(ForeignKey("similarity_groups.id", ondelete="RESTRICT"), index=True)
    size_min_m: Mapped[float] = mapped_column(sa.Float)
    size_max_m: Mapped[float] = mapped_column(sa.Float)
    position: Mapped[int]
    origin: Mapped[str] = mapped_column(sa.String(8), default="ontology", server_default="ontology")

    grasp_type: Mapped[GraspType] = relationship()
    shape_group: Mapped[SimilarityGroup] = relationship(foreign_keys=[shape_group_id])
    layout_group: Mapped[SimilarityGroup] = relationship(foreign_keys=[layout_group_id])
    part_templates: Mapped[list[PartTemplate]] = relationship(
        back_populates="category", cascade="all, delete-orphan", order_by="PartTemplate.position"
    )
    memberships: Mapped[list[Membership]] = relationship(back_populates="category", cascade="all, delete-orphan")


class PartTemplate(Base):
    """A part of a category, with the touch code of its functional grasp."""

    __tablename__ = "part_templates"
    __table_args__ = (sa.UniqueConstraint("category_id", "name"), _touch_code_check())

    id: Mapped[int] = mapped_column(primary_key=True)
    category_id: Mapped[int] = mapped_column(ForeignKey("categories.id", ondelete="CASCADE"))
    name: Mapped[str] = mapped_column(sa.String(64))
    position: Mapped[int]
    touch_code: Mapped[int]
    required: Mapped[bool] = mapped_column(default=True)

    category: Mapped[Category] = relationship(back_populates="part_templates")


class Membership(Base):
    """A category's group in one similarity partition; one per (category, kind)."""

    __tablename__ = "memberships"
    __table_args__ = (
        sa.UniqueConstraint("category_id", "kind"),
        sa.ForeignKeyConstraint(
            ["group_id", "kind"], ["similarity_groups.id", "similarity_groups.kind"], ondelete="RESTRICT"
        ),
        sa.CheckConstraint(one_of("kind", SIMILARITY_KINDS), name="kind"),
    )

    id: Mapped[int] = mapped_column(primary_key=True)
    category_id: Mapped[int] = mapped_column(ForeignKey("categories.id", ondelete="CASCADE"))
    group_id: Mapped[int] = mapped_column(index=True)
    kind: Mapped[str] = mapped_column(sa.String(16))

    category: Mapped[Category] = relationship(back_populates="memberships")
    group: Mapped[SimilarityGroup] = relationship(
        primaryjoin="foreign(Membership.group_id) == SimilarityGroup.id", viewonly=True
    )


# ------------------------------------------------------------------------------------ objects


class Object(Base):
    """A stored object (mesh). ``key`` is stable, e.g. ``hammer/0007``."""

    __tablename__ = "objects"
    __table_args__ = (
        sa.CheckConstraint(one_of("source", OBJECT_SOURCES), name="source"),
        sa.CheckConstraint(one_of("split", OBJECT_SPLITS), name="split"),
        sa.CheckConstraint(one_of("units", UNITS), name="units"),
        # the attach path's store draws (migration 0005): newest per category, a category's catalog rows
        sa.Index("ix_objects_draw_newest", "category_id", "split", "id"),
        sa.Index("ix_objects_draw_source", "category_id", "split", "source"),
    )

    id: Mapped[int] = mapped_column(primary_key=True)
    key: Mapped[str] = mapped_column(sa.String(128), unique=True)
    category_id: Mapped[int] = mapped_column(ForeignKey("categories.id", ondelete="RESTRICT"), index=True)
    source: Mapped[str] = mapped_column(sa.String(16))
    split: Mapped[str] = mapped_column(sa.String(8))
    mesh_path: Mapped[str] = mapped_column(sa.String(1024))
    mesh_sha256: Mapped[str] = mapped_column(sa.String(64))
    #: digest of the mesh content (key, vertices to the micrometre, faces, labels): see
    #: :mod:`ccfg.kg.catalog.fingerprint`; NULL for rows older than migration 0002 until refilled
    content_sha256: Mapped[str | None] = mapped_column(sa.String(64))
    units: Mapped[str] = mapped_column(sa.String(4), default="m")
    generator_params: Mapped[dict[str, Any] | None]
    created_at: Mapped[datetime] = _timestamp()

    category: Mapped[Category] = relationship()
    parts: Mapped[list[ObjectPart]] = relationship(
        back_populates="object", cascade="all, delete-orphan", passive_deletes=True
    )


class ObjectPart(Base):
    """A labelled part of an object, instance of a category's part template."""

    __tablename__ = "object_parts"
    __table_args__ = (
        sa.UniqueConstraint("object_id", "part_template_id"),
        _touch_code_check(),
        sa.CheckConstraint("face_count IS NULL OR face_count >= 0", name="face_count"),
        sa.CheckConstraint(
            "area_fraction IS NULL OR (area_fraction >= 0 AND area_fraction <= 1)", name="area_fraction"
        ),
        sa.Index("ix_object_parts_touch_code", "touch_code"),  # the codebook's loose index scan (migration 0006)
    )

    id: Mapped[int] = mapped_column(primary_key=True)
    object_id: Mapped[int] = mapped_column(ForeignKey("objects.id", ondelete="CASCADE"))
    part_template_id: Mapped[int] = mapped_column(ForeignKey("part_templates.id", ondelete="RESTRICT"), index=True)
    touch_code: Mapped[int]
    face_count: Mapped[int | None]
    area_fraction: Mapped[float | None] = mapped_column(sa.Float)

    object: Mapped[Object] = relationship(back_populates="parts")
    part_template: Mapped[PartTemplate] = relationship()


class SimilarityLink(Base):
    """An explicit similarity added by an admin: object-object or category-category, not both.

    The ends are stored ordered (``a < b``), so a link and its reverse are one row.
    """

    __tablename__ = "similarity_links"
    __table_args__ = (
        sa.CheckConstraint(one_of("kind", SIMILARITY_KINDS), name="kind"),
        sa.CheckConstraint(
            "(object_a_id IS NOT NULL AND object_b_id IS NOT NULL"
            " AND category_a_id IS NULL AND category_b_id IS NULL)"
            " OR (object_a_id IS NULL AND object_b_id IS NULL"
            " AND category_a_id IS NOT NULL AND category_b_id IS NOT NULL)",
            name="one_pair",
        ),
        sa.CheckConstraint("object_a_id <> object_b_id AND category_a_id <> category_b_id", name="distinct_ends"),
        # migration 0007: ends stored ordered, one row per (kind, a, b)
        sa.CheckConstraint("object_a_id < object_b_id AND category_a_id < category_b_id", name="ordered_ends"),
        sa.UniqueConstraint("kind", "object_a_id", "object_b_id"),
        sa.UniqueConstraint("kind", "category_a_id", "category_b_id"),
    )

    id: Mapped[int] = mapped_column(primary_key=True)
    kind: Mapped[str] = mapped_column(sa.String(16))
    object_a_id: Mapped[int | None] = mapped_column(ForeignKey("objects.id", ondelete="CASCADE"), index=True)
    object_b_id: Mapped[int | None] = mapped_column(ForeignKey("objects.id", ondelete="CASCADE"), index=True)
    category_a_id: Mapped[int | None] = mapped_column(ForeignKey("categories.id", ondelete="RESTRICT"), index=True)
    category_b_id: Mapped[int | None] = mapped_column(ForeignKey("categories.id", ondelete="RESTRICT"), index=True)
    note: Mapped[str] = mapped_column(sa.Text, default="")
    created_at: Mapped[datetime] = _timestamp()


# ------------------------------------------------------------------------ versioning and meta


class KgVersion(Base):
    """The knowledge-graph version: a single row (id 1) holding a monotonic counter."""

    __tablename__ = "kg_version"
    __table_args__ = (
        sa.CheckConstraint(f"id = {VERSION_ROW_ID}", name="single_row"),
        sa.CheckConstraint("version >= 0", name="version"),
    )

    id: Mapped[int] = mapped_column(primary_key=True, autoincrement=False)
    version: Mapped[int]
    updated_at: Mapped[datetime] = _timestamp()


class KgChange(Base):
    """One entry of the change log: the version a change produced and why."""

    __tablename__ = "kg_changes"

    id: Mapped[int] = mapped_column(primary_key=True)
    version: Mapped[int] = mapped_column(unique=True)
    reason: Mapped[str] = mapped_column(sa.Text)
    created_at: Mapped[datetime] = _timestamp()


class Meta(Base):
    """Key-value facts about the store, e.g. the catalog fingerprint (seed, generator, sha256)."""

    __tablename__ = "meta"

    key: Mapped[str] = mapped_column(sa.String(128), primary_key=True)
    value: Mapped[Any] = mapped_column(JSONType)
    updated_at: Mapped[datetime] = _timestamp()


class ModelCheckpoint(Base):
    """A registered model checkpoint; ``catalog_fingerprint`` names the data it was trained on."""

    __tablename__ = "model_checkpoints"
    __table_args__ = (sa.UniqueConstraint("name", "version"),)

    id: Mapped[int] = mapped_column(primary_key=True)
    name: Mapped[str] = mapped_column(sa.String(128))
    version: Mapped[int]
    sha256: Mapped[str] = mapped_column(sa.String(64))
    metrics: Mapped[dict[str, Any]] = mapped_column(JSONType, default=dict)
    catalog_fingerprint: Mapped[str | None] = mapped_column(sa.String(64))
    path: Mapped[str] = mapped_column(sa.String(1024))
    created_at: Mapped[datetime] = _timestamp()


# ------------------------------------------------------------------------------------ helpers


def current_version(session: Session) -> int:
    """The knowledge-graph version (0 before any change)."""
    return session.scalar(select(KgVersion.version).where(KgVersion.id == VERSION_ROW_ID)) or 0


def bump_version(session: Session, reason: str) -> int:
    """Increment the knowledge-graph version, log ``reason`` and return the new version.

    The increment is a single ``UPDATE ... RETURNING``, so concurrent writers serialise on the
    version row; the change becomes durable when the caller commits.
    """
    stmt = (
        update(KgVersion)
        .where(KgVersion.id == VERSION_ROW_ID)
        .values(version=KgVersion.version + 1, updated_at=utcnow())
        .returning(KgVersion.version)
        .execution_options(synchronize_session=False)
    )
    version = session.execute(stmt).scalar_one_or_none()
    if version is None:  # schema made without the migration's seed row
        version = 1
        session.add(KgVersion(id=VERSION_ROW_ID, version=version))
    session.add(KgChange(version=version, reason=reason))
    session.flush()
    return version


def get_meta(session: Session, key: str, default: Any = None) -> Any:
    """The ``meta`` value stored under ``key``, or ``default``."""
    row = session.get(Meta, key)
    return default if row is None else row.value


def set_meta(session: Session, key: str, value: Any) -> bool:
    """Store ``value`` under ``key``; returns whether anything changed (does not bump the version)."""
    row = session.get(Meta, key)
    if row is None:
        session.add(Meta(key=key, value=value))
    elif row.value != value:
        row.value, row.updated_at = value, utcnow()
    else:
        return False
    session.flush()
    return True


# ------------------------------------------------------------------------ cached model features


class ObjectEmbedding(Base):
    """Cached auto-encoder features of a stored object under one checkpoint (migration 0003).

    ``z`` (geometry only) and ``z_prime`` (geometry with touch codes) are little-endian float32
    vectors of ``dim`` values; ``label_sha256`` digests the per-point codes ``z_prime`` was encoded
    from, so a relabelled object is re-encoded instead of served stale.
    """

    __tablename__ = "object_embeddings"
    __table_args__ = (sa.UniqueConstraint("checkpoint_sha256", "object_id"), sa.CheckConstraint("dim > 0", name="dim"))

    id: Mapped[int] = mapped_column(primary_key=True)
    object_id: Mapped[int] = mapped_column(ForeignKey("objects.id", ondelete="CASCADE"), index=True)
    checkpoint_sha256: Mapped[str] = mapped_column(sa.String(64))
    label_sha256: Mapped[str] = mapped_column(sa.String(64))
    dim: Mapped[int]
    z: Mapped[bytes] = mapped_column(sa.LargeBinary)
    z_prime: Mapped[bytes] = mapped_column(sa.LargeBinary)
    created_at: Mapped[datetime] = _timestamp()


# ------------------------------------------------------------------------ service answers and jobs


class GraspAnswer(Base):
    """One answer of ``POST /v1/grasps`` (migration 0004): its candidates and what they were made for.

    ``subject`` names the object (key or upload name, category, grasp type, part names and touch
    codes, and ``mesh_path``: the labelled mesh under ``CCFG_HOME`` the scenes are drawn from);
    ``grasps`` holds the candidates best first, each the ``ccfg grasp --json`` record.

    Answers are kept for a time and up to a total size (migration 0008, :mod:`ccfg.service.workers.sweep`):
    ``size_bytes`` is the answer's size (its JSON text and its mesh file), measured by the sweep after the
    insert (``NULL`` until then); an expired answer stays as a tombstone, ``expired_at`` set and its
    payload emptied (``subject`` and ``timings`` ``{}``, ``grasps`` ``[]``), so that its id answers 410.
    ``ix_grasp_answers_expiry`` covers what the sweep reads, so that it never reads a payload (on SQLite a
    column after a large one is reached through its overflow pages).
    """

    __tablename__ = "grasp_answers"
    __table_args__ = (sa.Index("ix_grasp_answers_expiry", "expired_at", "created_at", "size_bytes"),)

    id: Mapped[str] = mapped_column(sa.String(32), primary_key=True)
    kg_version: Mapped[int]
    subject: Mapped[dict[str, Any]]
    grasps: Mapped[list[Any]]
    timings: Mapped[dict[str, Any]]
    created_at: Mapped[datetime] = _timestamp()
    size_bytes: Mapped[int | None] = mapped_column(sa.BigInteger)
    expired_at: Mapped[datetime | None]


class Job(Base):
    """A job of ``POST /v1/jobs`` (migration 0004): several objects, run by a worker.

    ``state`` goes queued -> running -> done | failed; ``result`` holds the answers when done,
    ``problem`` an RFC 9457 problem document when failed. Kept in the store, so a restart loses none.
    """

    __tablename__ = "jobs"
    __table_args__ = (
        sa.CheckConstraint(one_of("kind", JOB_KINDS), name="kind"),
        sa.CheckConstraint(one_of("state", JOB_STATES), name="state"),
    )

    id: Mapped[str] = mapped_column(sa.String(32), primary_key=True)
    kind: Mapped[str] = mapped_column(sa.String(16))
    state: Mapped[str] = mapped_column(sa.String(8), default="queued", index=True)
    request: Mapped[dict[str, Any]]
    result: Mapped[dict[str, Any] | None]
    problem: Mapped[dict[str, Any] | None]
    attempts: Mapped[int] = mapped_column(default=0)
    created_at: Mapped[datetime] = _timestamp()
    started_at: Mapped[datetime | None]
    finished_at: Mapped[datetime | None]
