"""LabelledMesh: validation and the binary PLY round trip."""

import hashlib

import numpy as np
import pytest
import trimesh

from ccfg.kg.mesh.labelled import LabelledMesh, PlyError, read_ply, read_ply_bytes


def _lm() -> LabelledMesh:
    mesh = trimesh.creation.icosphere(subdivisions=2, radius=0.05)
    mesh.vertices += np.array([0.01, -0.02, 0.3])
    labels = (mesh.triangles_center[:, 2] > 0.3).astype(int)
    return LabelledMesh(mesh, labels, ["bottom", "top"])


def test_validation():
    lm = _lm()
    with pytest.raises(ValueError):
        LabelledMesh(lm.mesh, lm.face_part[:-1], lm.part_names)
    with pytest.raises(ValueError):
        LabelledMesh(lm.mesh, lm.face_part + 5, lm.part_names)


def test_roundtrip_exact(tmp_path):
    lm = _lm()
    sha = lm.write_ply(tmp_path / "a.ply")
    back = read_ply(tmp_path / "a.ply")
    assert np.array_equal(back.mesh.vertices, lm.mesh.vertices)
    assert np.array_equal(back.mesh.faces, lm.mesh.faces)
    assert np.array_equal(back.face_part, lm.face_part)
    assert back.part_names == lm.part_names
    assert sha == hashlib.sha256((tmp_path / "a.ply").read_bytes()).hexdigest() == lm.sha256()
    assert back.to_ply_bytes() == lm.to_ply_bytes()


def test_bytes_deterministic_and_sensitive():
    lm = _lm()
    assert lm.to_ply_bytes() == _lm().to_ply_bytes()
    other = LabelledMesh(lm.mesh, 1 - lm.face_part, lm.part_names)
    assert other.sha256() != lm.sha256()


def test_trimesh_reads_our_ply():
    lm = _lm()
    m = trimesh.load(trimesh.util.wrap_as_stream(lm.to_ply_bytes()), file_type="ply", process=False)
    assert len(m.faces) == len(lm.mesh.faces)
    assert np.allclose(m.vertices, lm.mesh.vertices)


def test_reads_foreign_ply_without_labels():
    mesh = trimesh.creation.box((0.1, 0.2, 0.3))
    data = trimesh.exchange.ply.export_ply(mesh, encoding="binary")
    lm = read_ply_bytes(data, ["body"])
    assert len(lm.mesh.faces) == 12 and (lm.face_part == 0).all()
    ascii_data = trimesh.exchange.ply.export_ply(mesh, encoding="ascii")
    lm2 = read_ply_bytes(ascii_data)
    assert np.allclose(lm2.mesh.vertices, mesh.vertices, atol=1e-6)


def test_bad_input():
    with pytest.raises(PlyError):
        read_ply_bytes(b"not a ply")
    data = _lm().to_ply_bytes()
    with pytest.raises(PlyError):
        read_ply_bytes(data[:-10])


def test_area_fractions():
    fr = _lm().part_area_fractions()
    assert set(fr) == {"bottom", "top"}
    assert abs(sum(fr.values()) - 1) < 1e-9 and 0.4 < fr["top"] < 0.6
