import pytest
import trimesh

from ccfg.kg.catalog.build import insert_object, make, plan_tasks
from ccfg.kg.catalog.shapes import generate
from ccfg.kg.ontology import default_ontology
from ccfg.kg.settings import get_settings
from ccfg.kg.store.db import session_scope
from ccfg.synthesis.inputs import GraspInputError, from_mesh_file, from_store


def test_labelled_ply(tmp_path):
    g = generate("drill", 3)
    g.mesh.write_ply(tmp_path / "drill.ply")
    gi = from_mesh_file(tmp_path / "drill.ply", "drill")
    assert gi.grasp_type == "drill" and gi.frame == "pca"
    assert gi.touch_codes[gi.mesh.part_names.index("trigger")] == 8
    assert (gi.mesh.face_part == g.mesh.face_part).all()


@pytest.mark.parametrize("suffix", [".ply", ".obj"])
def test_unlabelled_mesh_is_refused(tmp_path, suffix):
    trimesh.creation.box((0.1, 0.02, 0.02)).export(tmp_path / f"box{suffix}")
    with pytest.raises(GraspInputError, match="no part labels"):
        from_mesh_file(tmp_path / f"box{suffix}", "hammer")


def test_bad_category_and_file(tmp_path):
    generate("hammer", 0).mesh.write_ply(tmp_path / "h.ply")
    with pytest.raises(GraspInputError, match="needs --category"):
        from_mesh_file(tmp_path / "h.ply", None)
    with pytest.raises(GraspInputError, match="unknown category"):
        from_mesh_file(tmp_path / "h.ply", "spaceship")
    with pytest.raises(GraspInputError, match="no such file"):
        from_mesh_file(tmp_path / "nope.ply", "hammer")
    with pytest.raises(GraspInputError, match="are not the parts of hammer"):
        from_mesh_file(_five_part_drill(tmp_path), "hammer")


def _five_part_drill(tmp_path):
    g = generate("drill", 0)  # part indices up to 4 do not fit the hammer's two parts
    g.mesh.write_ply(tmp_path / "d.ply")
    return tmp_path / "d.ply"


def test_from_store(sqlite_url, ccfg_home, make_store):
    engine = make_store(ccfg_home)
    task = next(t for t in plan_tasks(default_ontology()) if t.category == "mug")
    with session_scope(engine) as s:
        insert_object(s, make(task, ccfg_home))
    gi = from_store(task.key)
    assert gi.frame == "canonical" and gi.category == "mug" and gi.grasp_type == "mug"
    assert len(gi.touch_codes) == len(gi.mesh.part_names) == 2
    assert get_settings().home == ccfg_home
    with pytest.raises(GraspInputError, match="no object"):
        from_store("mug/9999")
