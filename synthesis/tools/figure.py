"""A contact sheet of synthesised grasps (``docs/grasps.png``): object by touch code, hand on it."""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

import numpy as np

from ccfg.kg.render.raster import Camera, contact_sheet, legend_for_codes, render
from ccfg.synthesis.hand.shadow_hand import license_path
from ccfg.synthesis.scene import GraspScene, grasp_pieces, view_angles

FIGURE_VIEWS = ("palm", "thumb")


def grasp_sheet(entries: list[tuple[Any, Any]], out: Path, views: tuple[str, ...] = FIGURE_VIEWS,
                tile: int = 300, ncols: int = 6) -> Path:
    """Write ``entries`` (``(GraspInput, Grasp)`` pairs) as a labelled sheet, ``views`` tiles each.

    The PNG shows the gymnasium-robotics hand meshes, so their licence is written beside it.
    """
    from ccfg.synthesis.synthesize import default_hand

    hand = default_hand()
    images, labels, codes = [], [], set()
    for gi, g in entries:
        lm = gi.mesh_in_metres()
        pose = g.palm_matrix()
        pieces = grasp_pieces(GraspScene(hand, g.q(), pose, lm, gi.touch_codes))
        codes |= {int(gi.touch_codes[k]) for k in np.unique(lm.face_part)}
        verdict = "ok" if g.success else "miss"
        for v in views:
            az, el = view_angles(v, pose)
            images.append(render(pieces, tile, tile, Camera(azimuth=az, elevation=el)))
            labels.append(f"{gi.category} ({gi.grasp_type}) {v} [{verdict}]")
    sheet = contact_sheet(images, labels, ncols, legend_for_codes(sorted(codes)))
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    sheet.save(out, format="PNG")
    shutil.copyfile(license_path(), out.with_name(f"{out.stem}.LICENSE.md"))
    return out


def grasp_figure(out: Path, categories: list[str], candidates: int = 8) -> int:
    """``docs/grasps.png``: the best of ``candidates`` grasps on the first test object of each category."""
    from ccfg.kg.catalog.build import first_objects
    from ccfg.synthesis.inputs import from_store
    from ccfg.synthesis.options import GraspOptions
    from ccfg.synthesis.synthesize import synthesize

    entries = []
    for key, _, _ in first_objects("test", 1, categories):
        gi = from_store(key)
        entries.append((gi, synthesize(gi.target(), GraspOptions(k=candidates, seed=0, rotation_prior="default"))[0]))
    grasp_sheet(entries, out)
    return len(entries)


#: The catalog category and the YCB scan (where one is of the type) shown for each grasp type.
TYPE_EXAMPLES: dict[str, tuple[str, str | None]] = {
    "hammer": ("hammer", "048_hammer"), "electric_shaver": ("flashlight", None),
    "drill": ("drill", "035_power_drill"),
    "lotion_pump": ("lotion_pump", None), "mug": ("mug", "025_mug"), "mouse": ("mouse", None),
    "pen": ("pen", "040_large_marker"), "scissors": ("scissors", "037_scissors"), "key": ("key", None),
}


def _verdict(g) -> str:
    c = g.criterion
    if c is None:
        return "criterion not assessed: " + (g.reason or "")[:40]
    m = ", ".join(f"{k.replace('_deg', '')} {v:.0f}" for k, v in c.measures.items() if k.endswith("_deg"))
    return f"{'meets' if c.met else 'misses'} {c.grasp_type} ({m}){'' if g.success else ' - no success'}"


def grasp_types_figure(out: Path, candidates: int = 8, tile: int = 260) -> Path:
    """``docs/grasp_types.png``: for each grasp type the best grasp (``success="holding"``, real mass) of
    a catalog test object and, where one is of the type, of a YCB scan, side by side (palm and thumb
    views each), labelled with the criterion's measures (degrees)."""
    from ccfg.kg.catalog.build import first_objects
    from ccfg.kg.scans.ycb import labelled_scan
    from ccfg.synthesis.inputs import GraspInput, from_store
    from ccfg.synthesis.options import GraspOptions
    from ccfg.synthesis.physics.mass import category_mass, ycb_mass
    from ccfg.synthesis.synthesize import default_hand, synthesize

    hand = default_hand()
    images, labels, codes = [], [], set()
    blank = np.full((tile, tile, 3), 255, np.uint8)
    for gtype, (cat, scan) in TYPE_EXAMPLES.items():
        (key, _, _), = first_objects("test", 1, [cat])
        inputs: list[Any] = [from_store(key)]
        if scan:
            s = labelled_scan(scan)
            inputs.append(GraspInput(scan, s.category, s.mesh, list(s.touch_codes), gtype, "m", "pca"))
        for gi in inputs:
            lm = gi.mesh_in_metres()
            mass = (ycb_mass(gi.name) if gi.name == scan else None) or category_mass(lm.mesh, gi.category)
            g = synthesize(gi.target(), GraspOptions(k=candidates, seed=0, rotation_prior="default", mass_kg=mass))[0]
            pose = g.palm_matrix()
            pieces = grasp_pieces(GraspScene(hand, g.q(), pose, lm, gi.touch_codes))
            codes |= {int(gi.touch_codes[k]) for k in np.unique(lm.face_part)}
            for v in FIGURE_VIEWS:
                az, el = view_angles(v, pose)
                images.append(render(pieces, tile, tile, Camera(azimuth=az, elevation=el)))
                labels.append(f"{gtype}: {gi.name} ({v})" if v == FIGURE_VIEWS[0] else _verdict(g))
        for _ in range(2 * (2 - len(inputs))):
            images.append(blank)
            labels.append("no YCB scan of this type")
    sheet = contact_sheet(images, labels, 4, legend_for_codes(sorted(codes)))
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    sheet.save(out, format="PNG")
    shutil.copyfile(license_path(), out.with_name(f"{out.stem}.LICENSE.md"))
    return out
