"""A triangle mesh with a part label on every face."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh


@dataclass
class LabelledMesh:
    """A mesh in metres, in its object frame, whose face ``f`` belongs to part ``part_names[face_part[f]]``.

    Attributes:
        mesh: the triangle mesh (metres, object frame).
        face_part: int array, shape ``(n_faces,)``, index into ``part_names`` for every face.
        part_names: the category's part list, in ontology order.
    """

    mesh: trimesh.Trimesh
    face_part: np.ndarray
    part_names: list[str]

    def __post_init__(self) -> None:
        self.face_part = np.asarray(self.face_part, dtype=np.int64)
        if self.face_part.shape != (len(self.mesh.faces),):
            raise ValueError(f"face_part has shape {self.face_part.shape}, mesh has {len(self.mesh.faces)} faces")
        if len(self.face_part) and (self.face_part.min() < 0 or self.face_part.max() >= len(self.part_names)):
            raise ValueError("face_part holds an index outside part_names")
