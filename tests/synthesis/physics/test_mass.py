"""Mass properties: a box by density and by mass, an open mesh through its convex hull, bad inputs; real
masses from the ontology (thin shells, heavy parts, a YCB scan's own mass)."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from ccfg.synthesis.physics.mass import (
    DEFAULT_DENSITY,
    MassError,
    combine,
    encloses_volume,
    longest_extent,
    mass_properties,
    real_mass_properties,
    shell_mass_properties,
)


@pytest.fixture(scope="module")
def hammer_lm():
    from ccfg.kg.catalog.shapes import generate

    return generate("hammer", 3).mesh


def test_box_by_density_and_by_mass():
    box = trimesh.creation.box((0.1, 0.2, 0.3))
    box.apply_translation([1.0, 2.0, 3.0])
    mp = mass_properties(box, density=1000.0)
    assert mp.mass == pytest.approx(6.0) and mp.volume_source == "mesh"
    np.testing.assert_allclose(mp.com, [1.0, 2.0, 3.0], atol=1e-12)
    np.testing.assert_allclose(np.diag(mp.inertia), 6.0 / 12 * np.array([0.2**2 + 0.3**2, 0.1**2 + 0.3**2,
                                                                         0.1**2 + 0.2**2]), rtol=1e-9)
    given = mass_properties(box, mass=0.3)
    assert given.mass == pytest.approx(0.3) and given.density == pytest.approx(0.3 / 0.006)
    moments, axes = mp.principal()
    np.testing.assert_allclose(axes @ np.diag(moments) @ axes.T, mp.inertia, atol=1e-12)
    assert np.linalg.det(axes) == pytest.approx(1.0)
    frame = mp.inertial_frame()
    np.testing.assert_allclose(frame[:3, 3], mp.com)


def test_open_mesh_uses_its_convex_hull(holed_cup, cup):
    assert encloses_volume(cup) and not encloses_volume(holed_cup)
    solid = mass_properties(cup)
    hull = mass_properties(holed_cup)
    assert solid.volume_source == "mesh" and hull.volume_source == "convex_hull"
    assert hull.volume == pytest.approx(holed_cup.convex_hull.volume)
    assert hull.mass > 3 * solid.mass  # the hull fills the cavity: a thin cup is mostly air
    assert solid.density == DEFAULT_DENSITY
    with pytest.raises(MassError):
        mass_properties(holed_cup, model="mesh")


@pytest.mark.parametrize("kwargs", [{"density": 0.0}, {"density": None}, {"mass": -1.0}, {"model": "shell"}])
def test_bad_inputs(kwargs):
    with pytest.raises(MassError):
        mass_properties(trimesh.creation.box((0.1, 0.1, 0.1)), **kwargs)


# ------------------------------------------------------------------ real masses (the ontology's)
def test_shell_of_a_sphere_has_the_thin_shell_inertia():
    sphere = trimesh.creation.icosphere(subdivisions=4, radius=0.05)
    shell = shell_mass_properties(sphere, 0.2)
    solid = mass_properties(sphere, mass=0.2)
    # thin shell 2/3 m r^2, solid ball 2/5 m r^2 (the icosphere is a little smaller than its radius)
    assert np.diag(shell.inertia) == pytest.approx([2 / 3 * 0.2 * 0.05**2] * 3, rel=0.01)
    assert np.diag(solid.inertia) == pytest.approx([2 / 5 * 0.2 * 0.05**2] * 3, rel=0.02)
    assert shell.mass == pytest.approx(0.2) and np.abs(shell.com).max() < 1e-9 and shell.volume_source == "shell"


def test_combine_uses_the_parallel_axis_theorem():
    a = mass_properties(trimesh.creation.box((0.02, 0.02, 0.02)), mass=1.0)
    b = mass_properties(trimesh.creation.box((0.02, 0.02, 0.02)).apply_translation([0.1, 0, 0]), mass=1.0)
    both = combine([a, b])
    assert both.mass == 2.0 and both.com == pytest.approx([0.05, 0, 0])
    # about y: each cube's own m a^2/6 plus m d^2 at d = 5 cm
    assert both.inertia[1, 1] == pytest.approx(2 * (0.02**2 / 6 + 0.05**2))


def test_masses_come_from_the_ontology(hammer_lm):
    from ccfg.kg.ontology import default_ontology

    onto = default_ontology()
    lm = hammer_lm
    props, info = real_mass_properties(lm.mesh, "hammer", labelled=lm)
    lo, hi = onto.masses["hammer"].kg
    assert lo <= props.mass <= hi and info["mass_kg"] == pytest.approx(props.mass)
    assert props.mass == pytest.approx(onto.mass_of("hammer", longest_extent(lm.mesh))[0])
    # the steel head takes 70 % of the mass: the centre of mass moves toward it from the uniform one's
    head = lm.mesh.submesh([np.flatnonzero(lm.face_part == lm.part_names.index("head"))], append=True)
    uniform = mass_properties(lm.mesh)
    toward = head.centroid - uniform.com
    assert (props.com - uniform.com) @ toward / np.linalg.norm(toward) > 0.3 * np.linalg.norm(toward)
    assert "YCB" in info["source"] and info["parts"] == {"head": 0.7}
    # a YCB scan's own published mass wins over the range
    for scan in ("048_hammer.ply", "048_hammer"):  # by file name or stem
        _, info = real_mass_properties(lm.mesh, "hammer", scan=scan)
        assert info["mass_kg"] == pytest.approx(0.665)
    # no category: the uniform density, said so
    props, info = real_mass_properties(lm.mesh, None)
    assert props.density == pytest.approx(500.0) and "no category" in info["source"]


def test_hollow_categories_are_shells_not_blocks():
    from ccfg.kg.catalog.shapes import generate

    lm = generate("electric_teapot", 0).mesh
    props, info = real_mass_properties(lm.mesh, "electric_teapot", labelled=lm)
    filled = mass_properties(lm.mesh, density=1000.0)  # the kettle filled at water's density
    assert info["model"] == "shell" and props.mass <= 1.5 < filled.mass
    assert props.volume_source == "shell"
