"""The YCB scans: where they are, which ontology category each is, and their ground-truth part labels.

The 20 scans (Google 16k YCB meshes, binary PLY in metres, arbitrary frames, not watertight; CC BY 4.0,
never copied into the repository) live in ``$CCFG_YCB_DIR``, by default the ``shared/meshes/ycb``
folder next to the repository root. ``ycb_labels.yaml`` (next to this module) maps 17 of them to an
ontology category and labels every face with one of the category's parts by reviewed geometric rules
(:mod:`ccfg.kg.scans.rules`); the other three have no category and come back unlabelled.

The labels come from the geometry and those rules alone, never from a model's prediction: they are
the ground truth that touch-code predictions are scored against.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np
import trimesh
import yaml

from ccfg.kg.errors import CcfgError
from ccfg.kg.mesh.labelled import LabelledMesh
from ccfg.kg.ontology import Ontology, default_ontology
from ccfg.kg.scans.rules import Frame, RuleError, check_spec, label_faces, scan_frame

__all__ = [
    "ENV_VAR",
    "LABELS_FILE",
    "REPO_ROOT",
    "ScanFolderError",
    "LabelledScan",
    "UnlabelledScan",
    "default_folder",
    "scan_folder",
    "scan_specs",
    "scan_names",
    "labelled_names",
    "unlabelled_names",
    "load_scan",
    "label_scan",
    "rule_frame",
    "labelled_scan",
    "labelled_scans",
    "unlabelled_scans",
    "check_labels",
]

ENV_VAR = "CCFG_YCB_DIR"
LABELS_FILE = Path(__file__).with_name("ycb_labels.yaml")
#: The repository root (``kg/scans/ycb.py`` -> two folders up from ``kg/``).
REPO_ROOT = Path(__file__).resolve().parents[2]


class ScanFolderError(CcfgError, FileNotFoundError):
    """Raised when the YCB scan folder (or a scan in it) is missing."""


@dataclass
class LabelledScan:
    """A YCB scan with a ground-truth part on every face.

    Attributes:
        name: the file stem, e.g. ``"035_power_drill"``.
        category: the ontology category.
        mesh: the scan (metres, its own frame, faces in file order) with its part labels, the
            category's part names in ontology order.
        touch_codes: one touch code per entry of ``mesh.part_names``, from the ontology.
        units: always ``"m"``.
        note: what the object is and anything the labels could not capture (parts left out and why).
    """

    name: str
    category: str
    mesh: LabelledMesh
    touch_codes: list[int]
    units: str = "m"
    note: str = ""

    def face_touch_codes(self) -> np.ndarray:
        """The touch code of every face (uint16)."""
        return np.asarray(self.touch_codes, dtype=np.uint16)[self.mesh.face_part]


@dataclass
class UnlabelledScan:
    """A YCB scan of an object outside the ontology's categories (no part labels)."""

    name: str
    mesh: trimesh.Trimesh
    units: str = "m"
    note: str = ""


def default_folder() -> Path:
    """``shared/meshes/ycb`` next to the repository root (resolved from this file, not the cwd)."""
    return (REPO_ROOT.parent / "shared" / "meshes" / "ycb").resolve()


def scan_folder(folder: str | os.PathLike[str] | None = None) -> Path:
    """The scan folder: ``folder``, else ``$CCFG_YCB_DIR``, else :func:`default_folder`; it must exist."""
    if folder is not None:
        path, how = Path(folder), "given"
    elif os.environ.get(ENV_VAR, "").strip():
        path, how = Path(os.environ[ENV_VAR].strip()), f"from {ENV_VAR}"
    else:
        path, how = default_folder(), f"the default; set {ENV_VAR} to use another"
    if not path.is_dir():
        raise ScanFolderError(f"YCB scan folder {path} ({how}) does not exist: it should hold the 20 YCB "
                              f"PLY scans (e.g. 035_power_drill.ply)")
    return path


@lru_cache(maxsize=1)
def _raw_specs() -> dict[str, Any]:
    data = yaml.safe_load(LABELS_FILE.read_text(encoding="utf-8"))
    if not isinstance(data, dict) or not isinstance(data.get("scans"), dict):
        raise RuleError(f"{LABELS_FILE.name}: needs a top-level 'scans' mapping")
    return data["scans"]


def scan_specs() -> dict[str, dict[str, Any]]:
    """Every scan's entry of ``ycb_labels.yaml`` by file stem, in file order (a copy)."""
    import copy

    return copy.deepcopy(_raw_specs())


def scan_names() -> list[str]:
    """All 20 scan stems, in file order."""
    return list(_raw_specs())


def labelled_names() -> list[str]:
    """The 17 scans with an ontology category."""
    return [n for n, s in _raw_specs().items() if s.get("category")]


def unlabelled_names() -> list[str]:
    """The 3 scans without one (bowl, skillet lid, medium clamp)."""
    return [n for n, s in _raw_specs().items() if not s.get("category")]


def _spec(name: str) -> dict[str, Any]:
    specs = _raw_specs()
    if name not in specs:
        raise KeyError(f"no YCB scan {name!r}; known: {', '.join(specs)}")
    return specs[name]


def load_scan(name: str, folder: str | os.PathLike[str] | None = None) -> trimesh.Trimesh:
    """The scan ``name`` (file stem) as it is on disk: ``process=False``, nothing merged or reordered."""
    _spec(name)
    path = scan_folder(folder) / f"{name}.ply"
    if not path.is_file():
        raise ScanFolderError(f"YCB scan {path} is missing from {path.parent}")
    mesh = trimesh.load(path, process=False, force="mesh")
    if not isinstance(mesh, trimesh.Trimesh) or not len(mesh.faces):
        raise ScanFolderError(f"{path} is not a triangle mesh")
    return mesh


def _note(name: str, spec: dict[str, Any]) -> str:
    words = [str(spec.get("note") or "").strip()]
    for part, why in (spec.get("absent") or {}).items():
        words.append(f"no {part}: {str(why).strip()}")
    words.append(str(spec.get("caveat") or "").strip())
    return "; ".join(w for w in words if w)


def rule_frame(name: str, mesh: trimesh.Trimesh) -> Frame:
    """The frame the rules of scan ``name`` are written in, for ``mesh`` (the scan as loaded)."""
    return scan_frame(mesh, _spec(name).get("frame"))


def label_scan(name: str, mesh: trimesh.Trimesh, onto: Ontology | None = None) -> LabelledScan:
    """Label ``mesh`` (the scan ``name``, faces in file order) by its rules."""
    spec = _spec(name)
    cat_name = spec.get("category")
    if not cat_name:
        raise KeyError(f"YCB scan {name!r} has no ontology category and no labels")
    cat = (onto or default_ontology()).categories[cat_name]
    face_part = label_faces(mesh, spec, cat.part_names, name)
    return LabelledScan(name, cat_name, LabelledMesh(mesh, face_part, cat.part_names),
                        [p.touch_code for p in cat.parts], "m", _note(name, spec))


def labelled_scan(name: str, folder: str | os.PathLike[str] | None = None) -> LabelledScan:
    """One labelled scan by file stem."""
    return label_scan(name, load_scan(name, folder))


def labelled_scans(folder: str | os.PathLike[str] | None = None) -> list[LabelledScan]:
    """The 17 scans with a category, each with ground-truth part labels, in file order."""
    path = scan_folder(folder)
    return [labelled_scan(n, path) for n in labelled_names()]


def unlabelled_scans(folder: str | os.PathLike[str] | None = None) -> list[UnlabelledScan]:
    """The 3 scans of entirely new categories (bowl, skillet lid, medium clamp), without labels."""
    path = scan_folder(folder)
    return [UnlabelledScan(n, load_scan(n, path), "m", _note(n, _spec(n))) for n in unlabelled_names()]


def check_labels(onto: Ontology | None = None) -> list[str]:
    """Every problem with ``ycb_labels.yaml`` that needs no scan: a category unknown or different from
    the ontology's YCB table, a rule naming a part outside its category, a required part neither
    labelled nor declared absent with a reason. Empty when sound."""
    onto = onto or default_ontology()
    errs = []
    specs = _raw_specs()
    table = {Path(f).stem: e.get("category") for f, e in onto.ycb.items()}
    if list(specs) != list(table):
        errs.append(f"scans {list(specs)} differ from the ontology's YCB table {list(table)}")
    for name, spec in specs.items():
        cat_name = spec.get("category")
        if cat_name != table.get(name):
            errs.append(f"{name}: category {cat_name!r}, the ontology says {table.get(name)!r}")
        if not cat_name:
            extra = set(spec) - {"category", "note"}
            if extra:
                errs.append(f"{name}: has no category, so no labelling keys {sorted(extra)}")
            continue
        if cat_name not in onto.categories:
            errs.append(f"{name}: unknown category {cat_name!r}")
            continue
        cat = onto.categories[cat_name]
        errs += check_spec(spec, cat.part_names, name)
        labelled = {spec.get("default")} | {r.get("part") for r in spec.get("rules") or [] if isinstance(r, dict)}
        for p in cat.parts:
            if p.required and p.name not in labelled and p.name not in (spec.get("absent") or {}):
                errs.append(f"{name}: required part {p.name!r} is neither labelled nor declared absent")
    return errs
