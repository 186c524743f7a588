"""GLB export of coloured pieces: one named node and one PBR material per piece (trimesh's exporter)."""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import trimesh

from ccfg.kg.render.pieces import Piece


def export_glb(pieces: Sequence[Piece], path: str | os.PathLike[str], *, y_up: bool = False) -> Path:
    """Write the pieces as a binary glTF scene, one named node per piece.

    Each node gets a PBR material (``baseColorFactor`` = the piece's colour, not metallic,
    double-sided; alpha blending when alpha < 1). Names default to ``piece_<i>`` and are made unique.

    Args:
        pieces: what to write (pieces without faces are left out).
        path: output ``.glb`` file; parent folders are created.
        y_up: rotate the z-up object frame to glTF's y-up convention (default: keep the frame).

    Returns:
        The path written.
    """
    from trimesh.visual.material import PBRMaterial
    from trimesh.visual.texture import TextureVisuals

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    scene = trimesh.Scene()
    seen: set[str] = set()
    for i, pc in enumerate(pieces):
        if not len(pc.faces):
            continue
        base = pc.name or f"piece_{i}"
        name, k = base, 1
        while name in seen:
            name, k = f"{base}_{k}", k + 1
        seen.add(name)
        mat = PBRMaterial(
            name=name,
            baseColorFactor=[float(x) for x in pc.rgba],
            metallicFactor=0.0,
            roughnessFactor=0.7,
            doubleSided=True,
            alphaMode="BLEND" if pc.rgba[3] < 1.0 else "OPAQUE",
        )
        mesh = trimesh.Trimesh(pc.vertices, pc.faces, process=False, visual=TextureVisuals(material=mat))
        if y_up:
            mesh.apply_transform(trimesh.transformations.rotation_matrix(-np.pi / 2, [1, 0, 0]))
        scene.add_geometry(mesh, node_name=name, geom_name=name)
    path.write_bytes(scene.export(file_type="glb"))
    return path
