"""``docs/touch_codes.png``: label beside prediction for seen and unseen catalog objects and for the scans.

Each object is two tiles, its label (left) and the prediction (right), faces coloured by touch code: a
face takes the code of the sample point nearest to its centroid. Predictions are the served model's with
PointNet++ groups.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ccfg.kg.mesh.labelled import LabelledMesh, coded_mesh


def write_figure(items: Sequence[tuple[str, LabelledMesh, Sequence[int], np.ndarray, np.ndarray, float]],
                 out: Path, ncols: int = 6, tile: int = 200) -> Path:
    """Write the figure.

    Args:
        items: ``(title, labelled mesh, its part codes, sample points (mesh frame), predicted codes, mIoU)``.
        out: the PNG.
        ncols: tiles per row (an even number: label and prediction side by side).
        tile: tile size in pixels.
    """
    from ccfg.kg.render.raster import pieces_from_labelled, render
    from ccfg.kg.render.sheet import contact_sheet, legend_for_codes

    images, labels, codes = [], [], set()
    for title, lm, part_codes, points, pred, miou in items:
        pred_lm, pred_codes = coded_mesh(lm.mesh, points, pred)
        images.append(render(pieces_from_labelled(lm, list(part_codes)), tile, tile, "iso"))
        images.append(render(pieces_from_labelled(pred_lm, pred_codes), tile, tile, "iso"))
        labels += [f"{title}: label", f"prediction (mIoU {100 * miou:.0f} %)"]
        codes |= {int(part_codes[k]) for k in np.unique(lm.face_part)} | set(pred_codes)
    sheet = contact_sheet(images, labels, ncols, legend_for_codes(sorted(codes)))
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    sheet.save(out, format="PNG")
    return out
