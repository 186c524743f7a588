"""Pictures of a simulated trial: one frame per snapshot, and strips of frames of several trials.

Frames are drawn in the *lab frame* (the object's frame at the start, gravity along the trial's axis;
for ``"-z"`` up is up in the picture) with one fixed camera per trial, so the lift and any slip show
as motion between frames. The hand is drawn from the gymnasium-robotics visual meshes (see its
``LICENSE.md``), the object in grey, the disturbance force as a red arrow from the centre of mass
(length 10 cm per ``m g``).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from ccfg.kg.render.raster import Camera
    from ccfg.synthesis.physics.mass import MassProperties
    from ccfg.synthesis.physics.runner import TrialResult

#: Frame size in pixels, camera azimuth and elevation (degrees, lab frame).
FRAME_PX, AZIMUTH, ELEVATION = 260, -60.0, 20.0
#: Arrow length per unit of the object's weight (m).
ARROW_M_PER_WEIGHT = 0.1
OBJECT_RGBA, ARROW_RGBA, HAND_RGBA = (0.62, 0.66, 0.72, 1.0), (0.85, 0.1, 0.1, 1.0), (0.93, 0.8, 0.55, 1.0)


def _arrow(start: np.ndarray, vec: np.ndarray):
    """A trimesh arrow from ``start`` along ``vec`` (m)."""
    import trimesh

    length = float(np.linalg.norm(vec))
    shaft = trimesh.creation.cylinder(radius=0.003, height=max(length - 0.012, 1e-3))
    shaft.apply_translation([0, 0, shaft.extents[2] / 2])
    head = trimesh.creation.cone(radius=0.008, height=0.012)
    head.apply_translation([0, 0, max(length - 0.012, 1e-3)])
    arrow = trimesh.util.concatenate([shaft, head])
    z = vec / length
    x = np.cross(z, [1.0, 0.0, 0.0] if abs(z[0]) < 0.9 else [0.0, 1.0, 0.0])
    x /= np.linalg.norm(x)
    tf = np.eye(4)
    tf[:3, :3] = np.stack([x, np.cross(z, x), z], 1)
    tf[:3, 3] = start
    arrow.apply_transform(tf)
    return arrow


def render_snapshot(snapshot, mesh, hand, com: np.ndarray, weight_n: float, camera: Camera) -> np.ndarray:
    """One frame ``(H, W, 3)`` uint8 of a :class:`~ccfg.synthesis.physics.runner.Snapshot` seen by ``camera``
    (the trial's, :func:`trial_frames`)."""
    import trimesh

    from ccfg.kg.render.raster import Piece, render
    from ccfg.synthesis.hand.meshes import HandStyle, hand_pieces

    obj_pose = np.asarray(snapshot.object)
    body = trimesh.Trimesh(np.asarray(mesh.vertices), np.asarray(mesh.faces), process=False)
    body.apply_transform(obj_pose)
    pieces = [Piece.from_trimesh(body, OBJECT_RGBA, "object")]
    pieces += hand_pieces(hand, np.asarray(snapshot.q), np.asarray(snapshot.palm), HandStyle(color=HAND_RGBA))
    force = np.asarray(snapshot.force)
    if weight_n > 0 and np.linalg.norm(force) > 0:
        c = (obj_pose @ np.append(com, 1.0))[:3]
        pieces.append(Piece.from_trimesh(_arrow(c, force / weight_n * ARROW_M_PER_WEIGHT), ARROW_RGBA, "force"))
    return render(pieces, FRAME_PX, FRAME_PX, camera)


def trial_frames(trial, mesh, hand, com: np.ndarray, mass: float, gravity: float = 9.81) -> list[np.ndarray]:
    """Frames of every snapshot of a trial, with one camera fitted to the start and the lifted hand."""
    from ccfg.kg.render.raster import Camera

    v = np.asarray(mesh.vertices)
    corners = np.array(np.meshgrid(*zip(v.min(0), v.max(0)))).reshape(3, -1).T
    pts = [np.asarray(s.object)[:3, :3] @ corners.T + np.asarray(s.object)[:3, 3:] for s in trial.snapshots]
    pts += [np.asarray(s.palm)[:3, 3:] + np.array([[-0.06, 0.06]] * 3)[:, [0, 1]] for s in trial.snapshots]
    allp = np.concatenate(pts, 1).T
    lo, hi = allp.min(0), allp.max(0)
    centre, radius = (lo + hi) / 2, float(np.linalg.norm(hi - lo) / 2) * 0.85
    camera = Camera(azimuth=AZIMUTH, elevation=ELEVATION, center=centre, radius=radius)
    return [render_snapshot(s, mesh, hand, com, mass * gravity, camera) for s in trial.snapshots]


def label(snapshot, trial) -> str:
    """``t=5.5 s lift`` and, on the last frame, the verdict."""
    text = f"t={snapshot.t:.1f} s {snapshot.phase}"
    if snapshot is trial.snapshots[-1]:
        text += f": {'held' if trial.success else 'FAILED (' + str(trial.reason) + ')'}, " \
                f"{trial.translation_m * 1000:.0f} mm, {trial.rotation_deg:.0f} deg"
    return text


def write_frames(trial, mesh, out_dir: Path, hand, simulator: str, props: MassProperties | None = None) -> list[Path]:
    """Write one PNG per snapshot of ``trial`` into ``out_dir`` (created); returns the paths.

    ``props`` places the disturbance arrow (centre of mass) and scales it (mass); without it none is drawn.
    """
    from PIL import Image

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    com = np.zeros(3) if props is None else props.com
    images = trial_frames(trial, mesh, hand, com, (props.mass if props is not None else None) or 0.0)
    paths = []
    for k, (s, im) in enumerate(zip(trial.snapshots, images)):
        path = out_dir / f"{simulator}_{trial.axis}_{k:02d}_{s.phase}_{s.t:05.2f}s.png"
        Image.fromarray(im).save(path)
        paths.append(path)
    return paths


def frame_strip(rows: Sequence[tuple[str, TrialResult, object, np.ndarray, float]], hand, out: Path) -> Path:
    """A sheet with one row of frames per trial: ``(title, trial, mesh, com, mass)`` each."""
    from ccfg.kg.render.raster import contact_sheet

    images, labels = [], []
    ncols = max(len(r[1].snapshots) for r in rows)
    for title, trial, mesh, com, mass in rows:
        frames = trial_frames(trial, mesh, hand, com, mass)
        for k, (s, im) in enumerate(zip(trial.snapshots, frames)):
            images.append(im)
            labels.append((f"{title}: " if k == 0 else "") + label(s, trial))
        for _ in range(ncols - len(frames)):
            images.append(np.full_like(frames[0], 255))
            labels.append("")
    sheet = contact_sheet(images, labels, ncols, [(HAND_RGBA, "hand"), (OBJECT_RGBA, "object"),
                                                  (ARROW_RGBA, "disturbance force (10 cm per m g)")])
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    sheet.save(out, format="PNG")
    return out
