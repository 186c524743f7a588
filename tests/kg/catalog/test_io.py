import json

import numpy as np
import pytest
import sqlalchemy as sa
import trimesh

from ccfg.kg import store
from ccfg.kg.catalog.build import CatalogError
from ccfg.kg.catalog.fingerprint import object_digest
from ccfg.kg.catalog.io import export_dir, face_labels_from_vertices, import_dir
from ccfg.kg.mesh.labelled import read_ply
from ccfg.kg.ontology import default_ontology
from ccfg.kg.store import db


def _hammer_mesh(scale=1.0):
    """A crude two-part hammer, not watertight on purpose (like a scan): handle + head boxes."""
    handle = trimesh.creation.box((0.03, 0.03, 0.28))
    head = trimesh.creation.box((0.11, 0.03, 0.04))
    head.apply_translation((0, 0, 0.15))
    mesh = trimesh.util.concatenate([handle, head])
    mesh.apply_scale(scale)
    labels = ["handle"] * len(handle.faces) + ["head"] * len(head.faces)
    return mesh, labels


def _write(folder, name, mesh, meta, suffix=".obj"):
    folder.mkdir(parents=True, exist_ok=True)
    mesh.export(folder / f"{name}{suffix}")
    (folder / f"{name}.json").write_text(json.dumps(meta))


@pytest.fixture
def engine(tmp_path, make_store):
    return make_store(tmp_path)


def _count(engine):
    with db.session_scope(engine) as s:
        return s.scalar(sa.select(sa.func.count()).select_from(store.Object))


def test_import_mm_then_export_round_trip(engine, tmp_path, make_store):
    mesh, labels = _hammer_mesh(scale=1000.0)
    _write(tmp_path / "in", "my_hammer", mesh, {"category": "hammer", "units": "mm", "face_labels": labels})
    keys = import_dir(engine, tmp_path / "home", tmp_path / "in")
    onto_parts = default_ontology().categories["hammer"].part_names
    assert len(keys) == 1 and keys[0].startswith("hammer/import-")
    assert import_dir(engine, tmp_path / "home", tmp_path / "in") == []  # idempotent
    with db.session_scope(engine) as s:
        o = s.scalars(sa.select(store.Object)).one()
        assert (o.source, o.units, o.split) == ("import", "mm", "train")
        assert o.content_sha256 == object_digest(o.key, read_ply(tmp_path / "home" / o.mesh_path, onto_parts))
        codes = {p.part_template.name: p.touch_code for p in o.parts}
        onto = default_ontology().categories["hammer"]
        assert codes == {p.name: p.touch_code for p in onto.parts}
        sha = o.mesh_sha256
    export_dir(engine, tmp_path / "home", tmp_path / "out", keys=keys)
    exported = json.loads((tmp_path / "out" / f"{keys[0].replace('/', '__')}.json").read_text())
    assert exported["units"] == "m" and exported["category"] == "hammer"
    assert exported["face_labels"] == labels
    ply = trimesh.load(tmp_path / "out" / f"{keys[0].replace('/', '__')}.ply", process=False)
    np.testing.assert_allclose(ply.extents.max(), 0.28 + 0.04 / 2 + 0.01, atol=1e-9)  # metres now
    # into a second store: same mesh bytes
    other = tmp_path / "other"
    other.mkdir()
    e2 = make_store(other)
    keys2 = import_dir(e2, other, tmp_path / "out")
    with db.session_scope(e2) as s:
        assert s.scalars(sa.select(store.Object.mesh_sha256)).one() == sha
    assert keys2 == keys


def test_vertex_labels():
    faces = np.array([[0, 1, 2], [2, 3, 0]])
    v = np.array([0, 0, 1, 1])
    np.testing.assert_array_equal(face_labels_from_vertices(faces, v), [0, 1])


@pytest.mark.parametrize("meta, match", [
    ({"category": "spaceship", "units": "m"}, "unknown category"),
    ({"category": "hammer", "units": "inch"}, "units must be"),
    ({"category": "hammer", "units": "m"}, "face_labels"),
    ({"category": "hammer", "units": "m", "face_labels": ["handle"]}, "one part per face"),
    ({"category": "hammer", "units": "mm", "face_labels": "LABELS"}, "implausible"),
    ({"category": "hammer", "units": "m", "face_labels": "BADNAME"}, "not parts of hammer"),
    ({"category": "hammer", "units": "m", "face_labels": "ONLYHANDLE"}, "required part"),
])
def test_bad_imports_are_refused_and_store_nothing(engine, tmp_path, meta, match):
    mesh, labels = _hammer_mesh()
    fixed = {"LABELS": labels, "BADNAME": ["grip"] * len(labels), "ONLYHANDLE": ["handle"] * len(labels)}
    if isinstance(meta.get("face_labels"), str):
        meta = meta | {"face_labels": fixed[meta["face_labels"]]}
    good, _ = _hammer_mesh()
    _write(tmp_path / "in", "a_good", good, {"category": "hammer", "units": "m", "face_labels": labels})
    _write(tmp_path / "in", "b_bad", mesh, meta)
    with pytest.raises(CatalogError, match=match):
        import_dir(engine, tmp_path / "home", tmp_path / "in")
    assert _count(engine) == 0  # the good file was not stored either


def test_non_finite_and_missing_mesh(engine, tmp_path):
    mesh, labels = _hammer_mesh()
    mesh.vertices[0] = [np.nan, 0, 0]
    _write(tmp_path / "in", "nan", mesh, {"category": "hammer", "units": "m", "face_labels": labels}, ".ply")
    with pytest.raises(CatalogError, match="non-finite"):
        import_dir(engine, tmp_path / "home", tmp_path / "in")
    (tmp_path / "in2").mkdir()
    (tmp_path / "in2" / "lonely.json").write_text(json.dumps({"category": "hammer"}))
    with pytest.raises(CatalogError, match="no mesh beside"):
        import_dir(engine, tmp_path / "home", tmp_path / "in2")
