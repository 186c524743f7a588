"""Where a grasp request's object comes from: a stored object key, a labelled mesh file, or an
unlabelled mesh file whose touch codes are predicted (:func:`from_unlabelled_mesh`).

Both give a :class:`GraspInput`: the labelled mesh in the caller's units, the per-part touch codes,
the grasp type and the frame handling (``"canonical"`` for catalog objects, which are already in
their canonical frame; ``"pca"`` for meshes from elsewhere, which are put in a PCA frame).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
import sqlalchemy as sa
import trimesh

from ccfg.kg import store
from ccfg.kg.errors import CcfgError
from ccfg.kg.mesh.frame import ObjectFrameError, check_surface
from ccfg.kg.mesh.labelled import (
    UNIT_SCALE,
    LabelledMesh,
    PlyError,
    PlyTooLarge,
    coded_mesh,
    ply_part_names,
    read_ply,
    read_ply_bytes,
)
from ccfg.kg.ontology import default_ontology
from ccfg.kg.settings import get_settings
from ccfg.kg.store.db import make_engine, session_scope
from ccfg.synthesis.synthesize import GraspTarget


class GraspInputError(CcfgError):
    """The object of a grasp request cannot be used (one-line message)."""


@dataclass
class GraspInput:
    """A labelled object to grasp.

    Attributes:
        name: object key or file name.
        category: ontology category (``None`` for a mesh whose touch codes were predicted).
        mesh: labelled mesh in the caller's units and frame.
        touch_codes: one touch code per part of ``mesh.part_names``.
        grasp_type: functional grasp type (from the ontology).
        units: ``"m"`` or ``"mm"``.
        frame: ``"canonical"`` (catalog objects, already in their canonical frame) or ``"pca"``.
    """

    name: str
    category: str | None
    mesh: LabelledMesh
    touch_codes: list[int]
    grasp_type: str
    units: str = "m"
    frame: Literal["pca", "canonical"] = "pca"

    def target(self) -> GraspTarget:
        """This object as a :class:`~ccfg.synthesis.synthesize.GraspTarget`: in its frame and units, with
        its category's mass by its size (``None`` for a predicted category: the grasp type's typical mass)."""
        from ccfg.synthesis.physics.mass import category_mass

        metres = self.mesh_in_metres()
        return GraspTarget(obj=self.mesh, grasp_type=self.grasp_type, touch_codes=self.touch_codes, frame=self.frame,
                           units=self.units, mass_kg=category_mass(metres.mesh, self.category), mesh=metres)

    def mesh_in_metres(self) -> LabelledMesh:
        """The mesh in the caller's frame, scaled to metres (the frame every answer is given in)."""
        mesh = trimesh.Trimesh(self.mesh.mesh.vertices * UNIT_SCALE[self.units], self.mesh.mesh.faces, process=False)
        return LabelledMesh(mesh, self.mesh.face_part, self.mesh.part_names)


def _category(name: str | None) -> str:
    onto = default_ontology()
    if name is None:
        raise GraspInputError("a mesh needs --category so that its part labels can be read")
    if name not in onto.categories:
        raise GraspInputError(f"unknown category {name!r}")
    return name


def from_store(key: str, home: Path | None = None) -> GraspInput:
    """A stored object (catalog, import, upload) by key, e.g. ``drill/0031``."""
    home = Path(home or get_settings().home)
    engine = make_engine()
    try:
        with session_scope(engine) as s:
            row = s.execute(
                sa.select(store.Object.mesh_path, store.Category.name, store.Object.source)
                .join(store.Category).where(store.Object.key == key)
            ).first()
    finally:
        engine.dispose()
    if row is None:
        raise GraspInputError(f"no object {key!r} in the store (see `ccfg catalog stats`)")
    mesh_path, category, source = row
    cat = default_ontology().categories[category]
    try:
        lm = read_ply(home / mesh_path, cat.part_names)
    except PlyError as exc:
        raise GraspInputError(f"object {key!r}: {exc}") from exc
    frame: Literal["pca", "canonical"] = "canonical" if source == "catalog" else "pca"
    return GraspInput(key, category, lm, [p.touch_code for p in cat.parts], cat.grasp_type, "m", frame)


def from_mesh_file(path: Path, category: str | None, units: str = "m") -> GraspInput:
    """A mesh file with part labels: a PLY with a face property ``part`` (index into the category's parts).

    Refused with a one-line :class:`GraspInputError`: a file that cannot be read, labels outside the
    category's parts, a PLY whose header names other parts than the category's (a mug's ``body handle``
    given as a hammer), a required part of the category with no face, no surface (every face degenerate),
    non-finite coordinates, or more faces than ``CCFG_MAX_FACES``.
    """
    path = Path(path)
    if not path.exists():
        raise GraspInputError(f"no such file: {path}")
    if not path.is_file():
        raise GraspInputError(f"not a file: {path}")
    unlabelled = (f"{path.name} has no part labels: a PLY with a face property 'part' is needed with --category "
                  "(leave --category out to predict its touch codes)")
    if path.suffix.lower() != ".ply":
        raise GraspInputError(unlabelled)
    name = _category(category)
    cat = default_ontology().categories[name]
    parts = ", ".join(cat.part_names)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise GraspInputError(f"cannot read {path}: {exc.strerror}") from exc
    if not data:
        raise GraspInputError(f"{path.name}: the file is empty")
    try:
        named = ply_part_names(data)
        if named is not None and named != cat.part_names:
            owners = [c.name for c in default_ontology().categories.values() if c.part_names == named]
            whose = f", those of {' or '.join(owners[:3])}" if owners else ""
            raise GraspInputError(f"{path.name}: its parts ({', '.join(named)}{whose}) are not the parts of {name} "
                                  f"({parts}): is --category right?")
        lm = read_ply_bytes(data, cat.part_names, require_labels=True, max_faces=get_settings().max_faces)
    except PlyTooLarge as exc:
        raise GraspInputError(f"{path.name}: {exc} (CCFG_MAX_FACES)") from exc
    except PlyError as exc:
        if "no face property" in str(exc):
            raise GraspInputError(unlabelled) from exc
        raise GraspInputError(f"{path.name}: {exc} (the category {name} has parts {parts})"
                              if "holds part" in str(exc) else f"{path.name}: {exc}") from exc
    try:
        check_surface(lm.mesh.vertices, lm.mesh.faces)
    except ObjectFrameError as exc:
        raise GraspInputError(f"{path.name}: {exc}") from exc
    missing = [p.name for p in cat.parts if p.required and p.name not in lm.present_parts()]
    if missing:
        raise GraspInputError(f"{path.name}: required part(s) {', '.join(missing)} of {name} have no faces: "
                              "is --category right?")
    return GraspInput(path.name, name, lm, [p.touch_code for p in cat.parts], cat.grasp_type, units, "pca")


def from_unlabelled_mesh(path: Path, units: str = "m", predictor: Any = None, seed: int = 0) -> tuple[GraspInput, Any]:
    """An unlabelled mesh file (PLY, OBJ, STL, OFF, GLB) in any frame: touch codes predicted, then grasped.

    The touch-code predictor (:class:`~ccfg.models.transfer.predictor.TouchCodePredictor`, the served
    checkpoints unless ``predictor`` is given) codes 2048 surface points; each face takes the code of its
    nearest point and the faces of one code form one part, so the answer's parts are the predicted
    touch-code regions. Returns the grasp input (category ``None``, grasp type predicted) and the
    prediction (a ``TouchCodeResult``). Predicted codes that touch nothing (every one 0: one part, code 0)
    are kept as they are: the synthesiser grasps such an object by its fallback
    (:mod:`ccfg.synthesis.fallback`, flagged in every candidate), not a refusal. Refused with a one-line
    :class:`GraspInputError`: a file that cannot be read, no surface, non-finite coordinates, a missing or
    stale model.
    """
    from ccfg.models.transfer.predictor import PredictorError, TouchCodePredictor, read_mesh

    path = Path(path)
    if not path.is_file():
        raise GraspInputError(f"no such file: {path}")
    try:
        tm = read_mesh(path, max_faces=get_settings().max_faces)
        check_surface(tm.vertices, tm.faces)
    except PlyTooLarge as exc:
        raise GraspInputError(f"{path.name}: {exc} (CCFG_MAX_FACES)") from exc
    except PredictorError as exc:  # its message names the file
        raise GraspInputError(str(exc)) from exc
    except (PlyError, ObjectFrameError) as exc:
        raise GraspInputError(f"{path.name}: {exc}") from exc
    try:
        predictor = predictor or TouchCodePredictor.from_settings()
        result = predictor.predict(mesh=tm, units=units, seed=seed)
    except CcfgError as exc:
        raise GraspInputError(f"{path.name}: {exc}") from exc
    points = np.asarray(result.points_m, dtype=np.float64) / UNIT_SCALE[units]
    coded, codes = coded_mesh(tm, points, np.asarray(result.codes))
    return GraspInput(path.name, None, coded, codes, str(result.grasp_type), units, "pca"), result
