"""Shape building blocks (labels through booleans) and the per-category generators."""

import json
import subprocess
import sys

import numpy as np
import pytest

from ccfg.kg.catalog.shapes import GenerationError, generate, registered
from ccfg.kg.catalog.shapes import blocks as b
from ccfg.kg.catalog.shapes.registry import FIT_MARGIN, Params, check_generated, finish, fit_size
from ccfg.kg.mesh.labelled import read_ply_bytes
from ccfg.kg.ontology import default_ontology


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
        lambda: b.handle((0, 0, 0), (0, 0, 0.12), 0.015, b.GripShape(swell=0.15, oval=1.3)),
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


# ------------------------------------------------------------------------------------- generators

FIRST_HALF = [
    "hammer", "axe", "mallet", "wrench", "screwdriver", "saw", "regular_pliers", "self_opening_pliers", "scissors",
    "drill", "glue_gun", "paint_roller", "utility_knife", "tape_measure", "key", "pan", "ladle", "knife", "spatula",
    "peeler", "teapot", "electric_teapot", "pitcher", "mug", "cup", "wine_glass", "spoon", "fork",
]
SEEDS = (0, 1, 2)


def test_first_half_registered():
    assert set(FIRST_HALF) <= set(registered())


@pytest.mark.parametrize("category", FIRST_HALF)
def test_generator_rules(category):
    cat = default_ontology().categories[category]
    floats: dict[str, set] = {}
    for seed in SEEDS:
        g = generate(category, seed)
        lm = g.mesh
        assert lm.part_names == cat.part_names
        assert lm.mesh.is_watertight
        assert len(lm.mesh.faces) <= 9000
        assert lm.face_part.min() >= 0 and lm.face_part.max() < len(cat.part_names)
        frac = lm.part_area_fractions()
        for p in cat.parts:
            if p.required:
                assert frac[p.name] >= 0.02, (seed, p.name, frac[p.name])
        v = lm.mesh.vertices
        ext = v.max(axis=0) - v.min(axis=0)
        assert cat.size_m[0] <= ext.max() <= cat.size_m[1]
        assert np.allclose((v.max(axis=0) + v.min(axis=0)) / 2, 0, atol=1e-9)
        assert check_generated(g) == []
        json.dumps(g.params)
        for k, val in g.params.items():
            if isinstance(val, float) and k != "fit_scale":
                floats.setdefault(k, set()).add(round(val, 9))
    varying = [k for k, vals in floats.items() if len(vals) == len(SEEDS)]
    assert len(varying) >= 4, varying


@pytest.mark.parametrize("category", FIRST_HALF)
def test_deterministic_bytes(category):
    a = generate(category, 7).mesh
    b_ = generate(category, 7).mesh
    assert a.to_ply_bytes() == b_.to_ply_bytes()
    assert a.sha256() == b_.sha256()
    back = read_ply_bytes(a.to_ply_bytes())
    assert np.array_equal(back.mesh.vertices, a.mesh.vertices) and np.array_equal(back.face_part, a.face_part)
    assert generate(category, 8).mesh.sha256() != a.sha256()


def test_deterministic_across_processes():
    code = ("from ccfg.kg.catalog.shapes import generate; "
            "print(generate('mug', 3).mesh.sha256(), generate('drill', 5).mesh.sha256())")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    generate("hammer", 1)  # a different history of manifold ids in this process
    assert out == [generate("mug", 3).mesh.sha256(), generate("drill", 5).mesh.sha256()]


OPTIONAL = [("drill", "battery"), ("tape_measure", "belt_clip"), ("knife", "bolster"), ("electric_teapot", "base")]


@pytest.mark.parametrize("category,part", OPTIONAL)
def test_optional_parts_sometimes(category, part):
    present = [generate(category, s).mesh.part_area_fractions()[part] > 0 for s in range(12)]
    assert 2 <= sum(present) <= 10, present


STRUCTURE = [("hammer", "style"), ("mug", "handle_shape"), ("scissors", "unequal_rings"), ("pan", "helper_handle"),
             ("saw", "style"), ("knife", "style"), ("wine_glass", "style")]


@pytest.mark.parametrize("category,param", STRUCTURE)
def test_structural_variation(category, param):
    assert len({generate(category, s).params[param] for s in range(12)}) >= 2


def test_generate_errors():
    with pytest.raises(KeyError):
        generate("no_such_category", 0)
    g = generate("mug", 0)
    g.mesh.face_part[:] = 0  # the handle disappears
    assert any("handle" in p for p in check_generated(g))
    assert issubclass(GenerationError, RuntimeError)


def test_split_regions_reunite_cleanly():
    shell = b.vessel(np.array([[0.03, 0.0], [0.04, 0.1]]), 0.003)
    top, bottom = b.split(shell, "z", 0.092)
    asm = b.Assembly(part_names=["body", "rim"])
    asm.add("body", bottom)
    asm.add("rim", top)
    lm = asm.build()
    assert lm.mesh.is_watertight
    c = lm.mesh.triangles_center
    assert (c[lm.face_part == 1, 2] > 0.092 - 1e-9).all() and (c[lm.face_part == 0, 2] < 0.092 + 1e-9).all()
    assert len(lm.mesh.split(only_watertight=False)) == 1


def test_cavity_cut_leaves_no_slivers():
    outer = np.array([[0.035, 0.0], [0.04, 0.05], [0.042, 0.1]])
    asm = b.Assembly(part_names=["body", "handle"])
    asm.add("body", b.vessel(outer, 0.004))
    asm.add("handle", b.tube(b.loop_handle((-0.0405, 0, 0.08), (-0.038, 0, 0.02), 0.03), 0.006))
    asm.cut(b.vessel_cavity(outer, 0.004), "body")
    lm = asm.build()
    assert lm.mesh.is_watertight and len(lm.mesh.split(only_watertight=False)) == 1


def test_fit_to_size_range():
    asm = b.Assembly("mug")
    asm.add("body", b.cylinder(0.1, 0.3))
    asm.add("handle", b.box((0.05, 0.05, 0.05), (-0.1, 0, 0)))
    raw = asm.build()
    assert raw.mesh.extents.max() == pytest.approx(0.3)  # build itself never scales
    p = Params(np.random.default_rng(0))
    g = finish(asm, p)
    lo, hi = default_ontology().categories["mug"].size_m
    assert g.mesh.mesh.extents.max() == pytest.approx(hi - FIT_MARGIN * (hi - lo))
    assert g.params["fit_scale"] == pytest.approx(g.mesh.mesh.extents.max() / 0.3) and g.params["fit_scale"] < 1
    np.testing.assert_array_equal(g.mesh.face_part, raw.face_part)
    small, k = fit_size(raw, (0.5, 0.6))
    assert k > 1 and small.mesh.extents.max() == pytest.approx(0.5 + FIT_MARGIN * 0.1)
    same, k = fit_size(raw, (0.2, 0.4))
    assert same is raw and k == 1.0
    exact, k = fit_size(raw, (0.5, 0.6), longest=0.25)
    assert exact.mesh.extents.max() == pytest.approx(0.25) and k == pytest.approx(0.25 / 0.3)


def test_every_generator_ends_with_the_one_size_fit():
    """``fit_scale`` is recorded by ``registry.finish`` for every category (there is no other fitting)."""
    for category in registered():
        g = generate(category, 0)
        assert isinstance(g.params["fit_scale"], float) and 0.5 < g.params["fit_scale"] < 2, category
