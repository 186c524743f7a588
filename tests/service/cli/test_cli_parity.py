"""The CLI refuses what the service refuses, in the service's words, on one stderr line: a size implausible
for the category, non-finite coordinates, a support plane the object cannot rest on; library banners and
warnings stay off stderr unless ``CCFG_DEBUG=1``."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh

from ccfg.kg.catalog.shapes import generate
from ccfg.kg.mesh.labelled import LabelledMesh
from ccfg.kg.ontology import default_ontology
from ccfg.kg.store.edits import EditError, check_labelled
from ccfg.service.cli.common import QuietImports, debugging
from ccfg.service.problems import Problem
from ccfg.service.settings import Settings
from ccfg.service.uploads import parse_mesh
from tests.service.conftest import one_error_line


def nan_ply(path: Path) -> Path:
    """A box whose first vertex is NaN (an ASCII PLY)."""
    box = trimesh.creation.box((0.1, 0.05, 0.05))
    v = np.asarray(box.vertices, dtype=np.float64).copy()
    v[0] = np.nan
    head = (f"ply\nformat ascii 1.0\nelement vertex {len(v)}\nproperty float x\nproperty float y\nproperty float z\n"
            f"element face {len(box.faces)}\nproperty list uchar int vertex_indices\nend_header\n")
    path.write_text(head + "".join(f"{a} {b} {c}\n" for a, b, c in v)
                    + "".join(f"3 {a} {b} {c}\n" for a, b, c in box.faces))
    return path


def test_a_mug_named_a_hammer_is_refused_as_the_service_refuses_it(tmp_path, run_cli):
    mug = generate("mug", 0).mesh
    LabelledMesh(mug.mesh, mug.face_part, ["head", "handle"]).write_ply(tmp_path / "mug.ply")  # hammer's parts
    hammer = default_ontology().categories["hammer"]
    labels = {"face_labels": [["head", "handle"][i] for i in mug.face_part]}
    with pytest.raises(EditError) as service:  # what the worker checks an uploaded labelled mesh with
        check_labelled("mug.ply", mug.mesh.vertices, mug.mesh.faces, labels, hammer, "m")
    code, out, err = run_cli("grasp", str(tmp_path / "mug.ply"), "--category", "hammer", "--candidates", "1")
    one_error_line(code, err, "implausible for a hammer")
    assert err.strip() == f"error: {service.value}" and out == ""


def test_touch_code_of_non_finite_coordinates_says_so_like_the_service(tmp_path, run_cli):
    path = nan_ply(tmp_path / "nan.ply")
    with pytest.raises(Problem) as service:
        parse_mesh(path.read_bytes(), "nan.ply", "ply", Settings(home=tmp_path, database_url="sqlite://"))
    code, out, err = run_cli("touch-code", str(path))
    one_error_line(code, err, "non-finite coordinates")
    assert err.strip() == f"error: {service.value.detail}" and out == ""


def ccfg(*args: str) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k != "CCFG_DEBUG"}
    return subprocess.run([sys.executable, "-m", "ccfg.service.cli", *args], capture_output=True, text=True,
                          env=env, timeout=300)


def test_a_support_plane_the_mug_cannot_rest_on_is_refused(tmp_path, run_cli):
    generate("mug", 0).mesh.write_ply(tmp_path / "mug.ply")
    code, out, err = run_cli("grasp", str(tmp_path / "mug.ply"), "--category", "mug", "--support-plane", "z=1",
                             "--candidates", "1")
    one_error_line(code, err, "support plane z=1 m is more than 5 cm outside the object's extent along z")


def test_a_grasp_failure_is_exactly_one_line_on_stderr(tmp_path):
    r = ccfg("grasp", str(nan_ply(tmp_path / "nan.ply")))  # pybullet (and its banner) is imported on this path
    assert r.returncode == 1 and r.stdout == ""
    assert r.stderr == "error: nan.ply: the mesh has non-finite coordinates (NaN or infinity)\n", r.stderr


def test_noisy_imports_are_silenced_unless_debugging(tmp_path, monkeypatch, capfd):
    (tmp_path / "noisy_banner.py").write_text("import os\nos.write(2, b'noisy build time: today\\n')\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    finder = QuietImports(["noisy_banner"])
    monkeypatch.setattr(sys, "meta_path", [finder, *sys.meta_path])
    import noisy_banner  # noqa: F401

    assert capfd.readouterr().err == ""
    sys.modules.pop("noisy_banner")
    sys.meta_path.remove(finder)
    import noisy_banner  # noqa: F401, F811

    assert capfd.readouterr().err == "noisy build time: today\n"  # the module does print: the finder hid it
    sys.modules.pop("noisy_banner")
    monkeypatch.setenv("CCFG_DEBUG", "1")
    assert debugging()
    monkeypatch.setenv("CCFG_DEBUG", "0")
    assert not debugging()
