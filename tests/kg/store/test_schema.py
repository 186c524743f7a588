"""The store's constraints and helpers, on the migrated schema (SQLite and PostgreSQL)."""

from collections.abc import Iterator
from datetime import UTC, datetime, timedelta, timezone

import pytest
import sqlalchemy as sa
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from ccfg.kg import store
from ccfg.kg.store import db


@pytest.fixture
def session(db_engine_ontology) -> Iterator[Session]:
    """A store with the ontology loaded and committed (rolled back and closed at the end)."""
    with db.session_factory(db_engine_ontology)() as s:
        yield s
        s.rollback()


def category(session: Session, name: str = "hammer") -> store.Category:
    return session.scalars(sa.select(store.Category).where(store.Category.name == name)).one()


def make_object(session: Session, key: str = "hammer/0001", **kw) -> store.Object:
    values = dict(key=key, category=category(session), source="catalog", split="train",
                  mesh_path=f"meshes/{key}.ply", mesh_sha256="0" * 64)
    obj = store.Object(**(values | kw))
    session.add(obj)
    session.flush()
    return obj


def rejects(session: Session, row: store.Base) -> None:
    """Assert that inserting ``row`` violates a constraint, then roll back."""
    session.add(row)
    with pytest.raises(IntegrityError):
        session.flush()
    session.rollback()


def test_foreign_keys_are_enforced(session):
    head = category(session).part_templates[0]
    rejects(session, store.ObjectPart(object_id=999_999, part_template_id=head.id, touch_code=0))


def test_sqlite_connections_have_foreign_keys_on(sqlite_url):
    engine = db.make_engine(sqlite_url)
    with engine.connect() as conn:
        assert conn.exec_driver_sql("PRAGMA foreign_keys").scalar() == 1
    engine.dispose()


@pytest.mark.parametrize("code", [70000, -1])
def test_touch_code_range_is_checked(session, code):
    hammer = category(session)
    rejects(session, store.PartTemplate(category_id=hammer.id, name="grip", position=9, touch_code=code))
    obj = make_object(session)
    rejects(session, store.ObjectPart(object_id=obj.id, part_template_id=hammer.part_templates[0].id, touch_code=code))


@pytest.mark.parametrize("column, value", [("source", "stolen"), ("split", "val"), ("units", "inch")])
def test_object_vocabularies_are_checked(session, column, value):
    with pytest.raises(IntegrityError):
        make_object(session, **{column: value})


def test_object_round_trip_and_cascade(session):
    obj = make_object(session, generator_params={"seed": 7, "scale": [1.0, 2.0]})
    for t in category(session).part_templates:
        obj.parts.append(store.ObjectPart(part_template=t, touch_code=t.touch_code, face_count=10, area_fraction=0.5))
    session.commit()
    session.expunge_all()
    loaded = session.scalars(sa.select(store.Object).where(store.Object.key == "hammer/0001")).one()
    assert loaded.generator_params == {"seed": 7, "scale": [1.0, 2.0]}
    assert loaded.created_at.tzinfo == UTC
    assert abs(loaded.created_at - datetime.now(UTC)) < timedelta(minutes=5)
    assert sorted(p.part_template.name for p in loaded.parts) == ["handle", "head"]
    session.execute(sa.delete(store.Object).where(store.Object.id == loaded.id))  # database-side cascade
    session.commit()
    assert session.scalar(sa.select(sa.func.count()).select_from(store.ObjectPart)) == 0


def test_object_key_is_unique(session):
    make_object(session)
    with pytest.raises(IntegrityError):
        make_object(session)


def test_timestamps_are_stored_in_utc(session):
    local = datetime(2026, 1, 2, 12, 0, tzinfo=timezone(timedelta(hours=2)))
    obj = make_object(session, created_at=local)
    session.commit()
    session.expunge_all()
    assert session.get(store.Object, obj.id).created_at == datetime(2026, 1, 2, 10, 0, tzinfo=UTC)
    with pytest.raises(sa.exc.StatementError, match="naive datetime"):
        make_object(session, key="hammer/0002", created_at=datetime(2026, 1, 2))


def test_one_membership_per_kind(session):
    hammer, other = category(session), category(session, "pen")
    shape_group = other.shape_group
    rejects(session, store.Membership(category_id=hammer.id, group_id=shape_group.id, kind="shape"))


def test_membership_kind_must_match_its_group(session):
    hammer = category(session)
    layout_group = category(session, "pen").layout_group
    session.execute(sa.delete(store.Membership).where(
        store.Membership.category_id == hammer.id, store.Membership.kind == "shape"))
    rejects(session, store.Membership(category_id=hammer.id, group_id=layout_group.id, kind="shape"))


def test_similarity_link_sets_exactly_one_pair(session):
    a, b = make_object(session, "hammer/0001"), make_object(session, "hammer/0002")
    hammer, axe = category(session), category(session, "axe")
    session.commit()
    rejects(session, store.SimilarityLink(kind="shape"))
    rejects(session, store.SimilarityLink(kind="shape", object_a_id=a.id, object_b_id=b.id,
                                          category_a_id=hammer.id, category_b_id=axe.id))
    rejects(session, store.SimilarityLink(kind="shape", object_a_id=a.id, category_b_id=axe.id))
    rejects(session, store.SimilarityLink(kind="shape", object_a_id=a.id, object_b_id=a.id))
    rejects(session, store.SimilarityLink(kind="color", category_a_id=hammer.id, category_b_id=axe.id))
    session.add_all([
        store.SimilarityLink(kind="shape", object_a_id=a.id, object_b_id=b.id, note="same mould"),
        store.SimilarityLink(kind="layout", category_a_id=hammer.id, category_b_id=axe.id),
    ])
    session.commit()
    assert session.scalar(sa.select(sa.func.count()).select_from(store.SimilarityLink)) == 2


def test_bump_version_counts_and_logs(session):
    start = store.current_version(session)
    assert [store.bump_version(session, f"change {i}") for i in range(3)] == [start + 1, start + 2, start + 3]
    session.commit()
    log = session.execute(sa.select(store.KgChange.version, store.KgChange.reason).order_by(store.KgChange.version))
    assert log.all()[-3:] == [(start + 1, "change 0"), (start + 2, "change 1"), (start + 3, "change 2")]
    assert store.current_version(session) == start + 3


def test_meta_values(session):
    fingerprint = {"seed": 0, "generator": "1.0", "sha256": "ab" * 32}
    assert store.set_meta(session, "catalog", fingerprint) is True
    assert store.set_meta(session, "catalog", dict(fingerprint)) is False
    session.commit()
    session.expunge_all()
    assert store.get_meta(session, "catalog") == fingerprint
    assert store.get_meta(session, "missing", 42) == 42


def test_checkpoint_name_and_version_are_unique(session):
    def checkpoint(version: int) -> store.ModelCheckpoint:
        return store.ModelCheckpoint(name="gat", version=version, sha256="f" * 64, path="ckpt/gat.pt",
                                     metrics={"acc": 0.9}, catalog_fingerprint="ab" * 32)
    session.add_all([checkpoint(1), checkpoint(2)])
    session.commit()
    rejects(session, checkpoint(1))


def test_sqlite_waits_for_another_writer(tmp_path):
    """A second process's write lock is waited for (30 s), not a "database is locked" after 5 s."""
    from ccfg.kg.store.db import SQLITE_BUSY_TIMEOUT_MS, make_engine

    engine = make_engine(f"sqlite:///{tmp_path / 'x.sqlite'}")
    with engine.connect() as c:
        assert c.exec_driver_sql("PRAGMA busy_timeout").scalar() == SQLITE_BUSY_TIMEOUT_MS == 30_000
    engine.dispose()
