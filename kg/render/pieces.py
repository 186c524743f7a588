"""Uniformly coloured triangle meshes (:class:`Piece`), what every picture and GLB scene is made of."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import trimesh

from ccfg.kg.mesh.labelled import LabelledMesh
from ccfg.kg.render.sheet import touch_code_color


@dataclass
class Piece:
    """One uniformly coloured triangle mesh.

    Attributes:
        vertices: float array ``(N, 3)``, metres.
        faces: int array ``(M, 3)``, counter-clockwise seen from outside.
        rgba: colour ``(4,)`` in ``0..1`` (an RGB triple gets alpha 1).
        name: optional name, used for GLB nodes.
    """

    vertices: np.ndarray
    faces: np.ndarray
    rgba: np.ndarray
    name: str | None = None

    def __post_init__(self) -> None:
        self.vertices = np.asarray(self.vertices, dtype=np.float64).reshape(-1, 3)
        self.faces = np.asarray(self.faces, dtype=np.int64).reshape(-1, 3)
        rgba = np.asarray(self.rgba, dtype=np.float64).ravel()
        if rgba.shape == (3,):
            rgba = np.append(rgba, 1.0)
        if rgba.shape != (4,) or not np.all((rgba >= 0.0) & (rgba <= 1.0)):
            raise ValueError(f"rgba must be 3 or 4 floats in 0..1, got {self.rgba!r}")
        self.rgba = rgba
        if not np.all(np.isfinite(self.vertices)):
            raise ValueError("vertices must be finite")
        if len(self.faces) and (self.faces.min() < 0 or self.faces.max() >= len(self.vertices)):
            raise ValueError("faces index outside vertices")

    @classmethod
    def from_trimesh(cls, mesh: trimesh.Trimesh, rgba: Sequence[float], name: str | None = None) -> Piece:
        """A piece from a trimesh mesh (vertices in metres)."""
        return cls(np.array(mesh.vertices), np.array(mesh.faces), np.asarray(rgba, dtype=float), name)


def pieces_from_labelled(lm: LabelledMesh, part_codes: Sequence[int]) -> list[Piece]:
    """One piece per part (parts without faces are left out), coloured by its touch code.

    Args:
        lm: the labelled mesh.
        part_codes: one touch code per entry of ``lm.part_names``.

    Returns:
        Pieces named after the parts, in part order.
    """
    if len(part_codes) != len(lm.part_names):
        raise ValueError(f"{len(part_codes)} codes for {len(lm.part_names)} parts")
    verts = np.asarray(lm.mesh.vertices, dtype=np.float64)
    faces = np.asarray(lm.mesh.faces, dtype=np.int64)
    out: list[Piece] = []
    for k, (name, code) in enumerate(zip(lm.part_names, part_codes)):
        f = faces[lm.face_part == k]
        if not len(f):
            continue
        used, inv = np.unique(f, return_inverse=True)
        out.append(Piece(verts[used], inv.reshape(-1, 3), np.array(touch_code_color(int(code))), name))
    return out


# ----------------------------------------------------------------------------------------------
# geometry preparation
