"""Shape building blocks (labels through booleans) and the per-category generators."""

import numpy as np
import pytest

from ccfg.kg.shapes import blocks as b


def _areas(lm):
    return np.bincount(lm.face_part, weights=lm.mesh.area_faces, minlength=len(lm.part_names))


def test_labels_survive_union():
    asm = b.Assembly(part_names=["box", "cyl"])
    asm.add("box", b.box((0.1, 0.1, 0.1)))
    asm.add("cyl", b.cylinder(0.03, 0.2, axis="x", seg=64))
    lm = asm.build()
    assert lm.mesh.is_watertight
    a_box, a_cyl = _areas(lm)
    hole = 2 * np.pi * 0.03**2
    assert a_box == pytest.approx(0.06 - hole, rel=0.01)
    assert a_cyl == pytest.approx(2 * np.pi * 0.03 * 0.1 + hole, rel=0.01)
    # box faces stay on the box surface, cylinder faces on the cylinder
    c = lm.mesh.triangles_center
    box_faces = c[lm.face_part == 0]
    assert (np.abs(box_faces).max(axis=1) > 0.05 - 1e-9).all()
    cyl_faces = c[lm.face_part == 1]
    assert (np.abs(cyl_faces[:, 0]) >= 0.05 - 1e-9).all()


def test_cut_labels_and_watertight():
    asm = b.Assembly(part_names=["body", "inside"])
    asm.add("body", b.cylinder(0.04, 0.1))
    asm.cut(b.cylinder(0.035, 0.1, center=(0, 0, 0.01)), "inside")
    lm = asm.build()
    assert lm.mesh.is_watertight
    a = _areas(lm)
    inner = 2 * np.pi * 0.035 * 0.09 + np.pi * 0.035**2
    assert a[1] == pytest.approx(inner, rel=0.02)


def test_paint_and_disconnected():
    asm = b.Assembly(part_names=["a", "b"])
    asm.add("a", b.sphere(0.05, seg=32))
    asm.paint("b", lambda c, n: c[:, 2] > 0.03)
    lm = asm.build()
    assert set(np.unique(lm.face_part)) == {0, 1}
    asm2 = b.Assembly(part_names=["a", "b"])
    asm2.add("a", b.sphere(0.01))
    asm2.add("b", b.sphere(0.01, center=(0.1, 0, 0)))
    with pytest.raises(b.ShapeError):
        asm2.build()


@pytest.mark.parametrize(
    "solid",
    [
        lambda: b.torus(0.03, 0.006),
        lambda: b.handle((0, 0, 0), (0, 0, 0.12), 0.015, swell=0.15, oval=1.3),
        lambda: b.vessel(np.array([[0.035, 0], [0.04, 0.05], [0.042, 0.1]]), 0.004),
        lambda: b.tube(b.loop_handle((0, 0, 0.08), (0, 0, 0.02), 0.03, "square"), 0.005),
        lambda: b.tube(b.loop_handle((0, 0, 0.08), (0, 0, 0.02), 0.03, "ear"), 0.005),
        lambda: b.rounded_box((0.05, 0.03, 0.02), 0.005),
        lambda: b.plate(b.round_outline(np.array([[0, 0], [0.03, 0], [0.03, 0.1], [0, 0.12]]), 0.004), 0.002),
        lambda: b.capsule((0, 0, 0), (0, 0, 0.1), 0.01, 0.005),
        lambda: b.solid_of_revolution(np.array([[0.02, 0], [0.03, 0.05], [0.01, 0.1]])),
    ],
)
def test_blocks_watertight(solid):
    m = b.to_trimesh(solid())
    assert m.is_watertight and m.volume > 0


def test_vessel_is_hollow():
    outer = np.array([[0.04, 0.0], [0.04, 0.1]])
    m = b.to_trimesh(b.vessel(outer, 0.004))
    solid = np.pi * 0.04**2 * 0.1
    assert 0.1 * solid < m.volume < 0.35 * solid
    assert m.bounds[1][2] == pytest.approx(0.1, abs=1e-3)


def test_plate_frame():
    m = b.to_trimesh(b.plate(np.array([[0, 0], [0.02, 0], [0.02, 0.1], [0, 0.1]]), 0.002))
    assert np.allclose(m.bounds, [[0, -0.001, 0], [0.02, 0.001, 0.1]])
