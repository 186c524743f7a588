"""Mass properties: a box by density and by mass, an open mesh through its convex hull, bad inputs."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from ccfg.synthesis.physics.mass import DEFAULT_DENSITY, MassError, encloses_volume, mass_properties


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
