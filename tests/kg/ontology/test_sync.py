"""Loading the ontology into the store: counts, idempotence, versioning, refusing to orphan objects."""

import dataclasses
from collections import Counter

import pytest
import sqlalchemy as sa
from sqlalchemy.orm import Session

from ccfg.kg import store
from ccfg.kg.ontology import Category, Ontology, default_ontology
from ccfg.kg.ontology.sync import OntologyConflictError, load_into


def dump(session: Session) -> dict[str, list[tuple]]:
    """Every row of every store table, in primary-key order."""
    out = {}
    for table in store.Base.metadata.sorted_tables:
        rows = session.execute(sa.select(table).order_by(*table.primary_key.columns))
        out[table.name] = [tuple(r) for r in rows]
    return out


def count(session: Session, model: type[store.Base]) -> int:
    return session.scalar(sa.select(sa.func.count()).select_from(model))


def with_categories(onto: Ontology, categories: dict[str, Category]) -> Ontology:
    return dataclasses.replace(onto, categories=categories)


def without_category(onto: Ontology, name: str) -> Ontology:
    return with_categories(onto, {n: c for n, c in onto.categories.items() if n != name})


def with_parts(onto: Ontology, name: str, parts: tuple) -> Ontology:
    return with_categories(onto, onto.categories | {name: dataclasses.replace(onto.categories[name], parts=parts)})


@pytest.fixture
def onto() -> Ontology:
    return default_ontology()


@pytest.fixture
def loaded(db_session: Session, onto: Ontology) -> Session:
    report = load_into(db_session, onto)
    db_session.commit()
    assert report.changed and report.version == 1
    return db_session


def add_object(session: Session, category: str, parts: tuple[str, ...] = ()) -> None:
    cat = session.scalars(sa.select(store.Category).where(store.Category.name == category)).one()
    obj = store.Object(key=f"{category}/0001", category=cat, source="catalog", split="train",
                       mesh_path="m.ply", mesh_sha256="0" * 64)
    obj.parts = [store.ObjectPart(part_template=t, touch_code=t.touch_code)
                 for t in cat.part_templates if t.name in parts]
    session.add(obj)
    session.commit()


def test_counts_and_partitions(loaded, onto):
    s = loaded
    assert count(s, store.Category) == 51
    assert count(s, store.GraspType) == 9
    assert count(s, store.PartTemplate) == sum(len(c.parts) for c in onto.categories.values())
    groups = Counter(s.scalars(sa.select(store.SimilarityGroup.kind)))
    assert groups == {"shape": 12, "layout": 17, "grasp_type": 9}
    kinds = s.execute(sa.select(store.Membership.category_id, store.Membership.kind)).all()
    assert Counter(kinds) == {(c, k): 1 for c in s.scalars(sa.select(store.Category.id)) for k in groups}
    for c in s.scalars(sa.select(store.Category)):
        by_kind = {m.kind: m.group.name for m in c.memberships}
        assert by_kind == {k: onto.categories[c.name].group(k) for k in groups}
        assert (c.shape_group.name, c.layout_group.name, c.grasp_type.name) == (
            by_kind["shape"], by_kind["layout"], by_kind["grasp_type"])
    names = s.scalars(sa.select(store.Category.name).order_by(store.Category.position)).all()
    assert names == list(onto.categories)
    assert store.current_version(s) == 1


def test_second_load_changes_nothing(loaded, onto):
    before = dump(loaded)
    report = load_into(loaded, onto)
    loaded.commit()
    assert not report.changed and report.version == 1
    assert dump(loaded) == before


def test_a_change_bumps_the_version_once(loaded, onto):
    hammer = onto.categories["hammer"]
    head = dataclasses.replace(hammer.part("head"), touch_code=0b101)
    changed = with_parts(onto, "hammer", (head, *hammer.parts[1:]))
    ids = dump(loaded)["part_templates"]
    report = load_into(loaded, changed)
    loaded.commit()
    assert report.version == 2 and dict(+report.updated) == {"part_templates": 1}
    assert store.current_version(loaded) == 2
    row = loaded.scalars(sa.select(store.PartTemplate).join(store.Category)
                         .where(store.Category.name == "hammer", store.PartTemplate.name == "head")).one()
    assert row.touch_code == 0b101
    assert [r[0] for r in dump(loaded)["part_templates"]] == [r[0] for r in ids]
    assert load_into(loaded, changed).version == 2  # and loading it again changes nothing


def test_removing_a_used_category_is_refused(loaded, onto):
    add_object(loaded, "hammer")
    before = dump(loaded)
    with pytest.raises(OntologyConflictError) as err:
        load_into(loaded, without_category(onto, "hammer"))
    message = str(err.value)
    assert "'hammer'" in message and "1 stored object" in message and "\n" not in message
    assert dump(loaded) == before  # nothing was written, not even flushed
    loaded.rollback()
    assert dump(loaded) == before


def test_removing_a_used_part_is_refused(loaded, onto):
    add_object(loaded, "hammer", parts=("head",))
    before = dump(loaded)
    with pytest.raises(OntologyConflictError, match="part 'head' of category 'hammer' is used by 1 stored object"):
        load_into(loaded, with_parts(onto, "hammer", onto.categories["hammer"].parts[1:]))
    loaded.rollback()
    assert dump(loaded) == before


def test_removing_a_category_linked_by_an_admin_is_refused(loaded, onto):
    ids = {name: id_ for name, id_ in loaded.execute(sa.select(store.Category.name, store.Category.id))}
    loaded.add(store.SimilarityLink(kind="shape", category_a_id=ids["hammer"], category_b_id=ids["axe"]))
    loaded.commit()
    with pytest.raises(OntologyConflictError, match="'axe' is used by 1 similarity link"):
        load_into(loaded, without_category(onto, "axe"))


def test_removing_unused_categories_and_parts_works(loaded, onto):
    add_object(loaded, "hammer", parts=("handle",))
    smaller = with_parts(without_category(onto, "pen"), "hammer", onto.categories["hammer"].parts[1:])
    report = load_into(loaded, smaller)
    loaded.commit()
    assert report.version == 2
    assert report.deleted == {"categories": 1, "part_templates": 1 + len(onto.categories["pen"].parts),
                              "memberships": 3}
    assert count(loaded, store.Category) == 50 and count(loaded, store.Membership) == 150
    names = loaded.scalars(sa.select(store.PartTemplate.name).join(store.Category)
                           .where(store.Category.name == "hammer")).all()
    assert names == ["handle"]
    assert load_into(loaded, onto).version == 3  # and back
