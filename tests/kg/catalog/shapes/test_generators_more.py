"""Generators of the containers / electronics / personal-care / stationery categories (23 categories).

For every category: three seeds are deterministic (identical PLY bytes), watertight, correctly labelled,
every required part holds >= 2 % of the surface, the longest extent lies inside ``size_m``, at least four
continuous parameters vary across the seeds, and optional parts appear for some seeds and not others.
"""

from __future__ import annotations

import hashlib

import pytest

from ccfg.kg.catalog.shapes import generate, part_areas, registered
from ccfg.kg.ontology import default_ontology

CATEGORIES = [
    # containers.py
    "bottle", "detergent_bottle", "lotion_pump", "spray_can", "trigger_sprayer",
    # electronics.py
    "mouse", "gun", "barcode_scanner", "hair_dryer", "flashlight", "microphone", "remote_control", "camera",
    # personal_care.py
    "electric_shaver", "electric_toothbrush", "scratcher", "hairbrush", "perfume", "tweezers",
    # stationery.py
    "pen", "paintbrush", "stapler", "usb_drive",
]
SEEDS = (0, 1, 2)
OPTIONAL_SEEDS = range(8)


def _sha(g) -> str:
    return hashlib.sha256(g.mesh.to_ply_bytes()).hexdigest()


def test_all_registered():
    reg = set(registered())
    assert set(CATEGORIES) <= reg, sorted(set(CATEGORIES) - reg)


@pytest.mark.parametrize("category", CATEGORIES)
def test_generator_contract(category):
    cat = default_ontology().categories[category]
    lo, hi = cat.size_m
    gens = []
    for seed in SEEDS:
        g = generate(category, seed)
        again = generate(category, seed)
        assert _sha(g) == _sha(again), f"{category} seed {seed} is not deterministic"
        assert g.params == again.params
        lm = g.mesh
        assert lm.mesh.is_watertight
        assert lm.part_names == cat.part_names
        assert lm.face_part.min() >= 0 and lm.face_part.max() < len(cat.part_names)
        frac = part_areas(lm)
        for i, part in enumerate(cat.parts):
            if part.required:
                assert frac[i] >= 0.02, f"{category} seed {seed}: {part.name} has {frac[i]:.1%}"
            else:
                assert frac[i] == 0 or frac[i] >= 0.02, f"{category} seed {seed}: {part.name} has {frac[i]:.1%}"
        ext = lm.mesh.extents.max()
        assert lo - 1e-6 <= ext <= hi + 1e-6, f"{category} seed {seed}: longest extent {ext:.4f}"
        assert 1000 <= len(lm.mesh.faces) <= 9000, f"{category} seed {seed}: {len(lm.mesh.faces)} faces"
        gens.append(g)
    assert len({_sha(g) for g in gens}) == len(gens), f"{category}: seeds give identical meshes"
    # at least four continuous parameters (drawn for every seed) vary across the seeds
    keys = set.intersection(*(set(g.params) for g in gens))
    varying = [k for k in keys
               if all(isinstance(g.params[k], float) for g in gens) and k != "fit_scale"
               and len({round(g.params[k], 9) for g in gens}) == len(gens)]
    assert len(varying) >= 4, f"{category}: only {sorted(varying)} vary"


@pytest.mark.parametrize("category", [c for c in CATEGORIES
                                      if any(not p.required for p in default_ontology().categories[c].parts)])
def test_optional_parts_vary(category):
    cat = default_ontology().categories[category]
    present = {p.name: [] for p in cat.parts if not p.required}
    for seed in OPTIONAL_SEEDS:
        names = set(generate(category, seed).mesh.present_parts())
        for n in present:
            present[n].append(n in names)
    for n, flags in present.items():
        assert any(flags) and not all(flags), f"{category}: optional {n} present in {sum(flags)}/{len(flags)} seeds"


def test_functional_parts_where_the_hand_is():
    """Spot checks of the frames: triggers in front of grips, switches on the +x face, buttons on top."""

    def centroid(g, part):
        lm = g.mesh
        k = lm.part_names.index(part)
        c = lm.mesh.triangles_center[lm.face_part == k]
        w = lm.mesh.area_faces[lm.face_part == k]
        return (c * w[:, None]).sum(0) / w.sum()

    for seed in SEEDS:
        g = generate("gun", seed)
        assert centroid(g, "trigger")[0] > centroid(g, "grip")[0]
        assert centroid(g, "trigger")[2] > centroid(g, "grip")[2]
        g = generate("trigger_sprayer", seed)
        assert centroid(g, "trigger")[0] > centroid(g, "neck")[0]
        assert centroid(g, "head")[2] > centroid(g, "trigger")[2]
        for cat, sw, body in (("flashlight", "switch", "body"), ("microphone", "switch", "handle"),
                              ("electric_shaver", "switch", "body"), ("electric_toothbrush", "switch", "handle"),
                              ("remote_control", "buttons", "body")):
            g = generate(cat, seed)
            assert centroid(g, sw)[0] > centroid(g, body)[0] + 0.005, cat
        g = generate("mouse", seed)
        left, right = centroid(g, "left_button"), centroid(g, "right_button")
        assert left[1] > 0 > right[1] and left[0] > centroid(g, "body")[0]
        g = generate("camera", seed)
        assert centroid(g, "shutter_button")[2] > centroid(g, "body")[2] + 0.02
        assert centroid(g, "grip")[0] > 0.02 and centroid(g, "lens")[1] > 0.01


def test_deterministic_across_processes():
    import subprocess
    import sys

    code = ("from ccfg.kg.catalog.shapes import generate; "
            "print(generate('mouse', 3).mesh.sha256(), generate('hairbrush', 4).mesh.sha256())")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    generate("gun", 1)  # a different history of manifold ids in this process
    assert out == [generate("mouse", 3).mesh.sha256(), generate("hairbrush", 4).mesh.sha256()]


STRUCTURE = [("bottle", "has_neck"), ("bottle", "cap_style"), ("gun", "style"), ("hair_dryer", "nozzle_style"),
             ("flashlight", "head_style"), ("microphone", "head_style"), ("camera", "lens_style"),
             ("electric_shaver", "head_style"), ("electric_toothbrush", "head_style"), ("hairbrush", "head_style"),
             ("perfume", "body_style"), ("tweezers", "tip_style"), ("pen", "style"), ("paintbrush", "style"),
             ("usb_drive", "connector"), ("spray_can", "actuator_style"), ("remote_control", "has_dpad")]


@pytest.mark.parametrize("category,param", STRUCTURE)
def test_structural_variation(category, param):
    assert len({generate(category, s).params[param] for s in range(10)}) >= 2
