"""A contact sheet of synthesised grasps (``docs/grasps.png``): object by touch code, hand on it."""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

import numpy as np

from ccfg.kg.render.raster import contact_sheet, legend_for_codes, render
from ccfg.synthesis.hand.shadow_hand import license_path
from ccfg.synthesis.scene import grasp_pieces, view_angles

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
        pieces = grasp_pieces(hand, g.q(), pose, lm, gi.touch_codes)
        codes |= {int(gi.touch_codes[k]) for k in np.unique(lm.face_part)}
        verdict = "ok" if g.success else "miss"
        for v in views:
            az, el = view_angles(v, pose)
            images.append(render(pieces, tile, tile, azimuth=az, elevation=el))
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

    entries = []
    for key, _, _ in first_objects("test", 1, categories):
        gi = from_store(key)
        entries.append((gi, gi.synthesize(k=candidates, seed=0, rotation_prior="default")[0]))
    grasp_sheet(entries, out)
    return len(entries)
