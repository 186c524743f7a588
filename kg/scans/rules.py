"""Part labels from geometry: a scan frame and first-match rules on face centroids.

A scan's labelling spec (one entry of ``ycb_labels.yaml``) is plain data::

    frame: {kind: table, x_toward: [1, 0, 0]}   # where the rule coordinates live (see Frame)
    default: body                               # the part of every face no rule claims
    rules:                                      # first matching rule wins
      - part: handle
        why: "the handle: the slim bar on -x"   # what the rule captures, for a reviewer
        box: {x: [null, -0.02]}                 # one or more tests; a face must pass all of them
    absent: {switch: "too small to see in the scan"}   # parts of the category left unlabelled, and why
    caveat: "anything else a user of the labels should know"

Tests, all on a face's centroid ``p = (x, y, z)`` in the frame, in metres (``null`` = unbounded):

* ``box: {x: [lo, hi], y: [lo, hi], z: [lo, hi]}`` -- ``lo <= p_axis <= hi`` on every axis given;
* ``cylinder: {axis: z, at: [a, b], r: [lo, hi], h: [lo, hi]}`` -- distance from the line along
  ``axis`` through ``at`` (the two other coordinates in x, y, z order) within ``r``, and the
  coordinate along ``axis`` within ``h``;
* ``profile: {axis: z, at: [a, b], radius: [[h0, r0], [h1, r1], ...], offset: [lo, hi], h: [lo, hi]}`` --
  like ``cylinder``, but the distance from the axis is measured against a radius that varies along it
  (piecewise linear through the ``[h, r]`` points, held constant beyond the ends): ``distance - r(h)``
  within ``offset``. It follows a tapered body of revolution (a jug's wall) so that what sticks out of
  it (a handle, a spout) can be told from it;
* ``sphere: {at: [x, y, z], r: [lo, hi]}`` -- distance from ``at`` within ``r``;
* ``plane: {point: [x, y, z], normal: [nx, ny, nz]}`` -- on the side the normal points to
  (``(p - point) . normal >= 0``);
* ``facing: {dir: [dx, dy, dz], min: c}`` -- the face's unit normal ``n`` has ``n . dir/|dir| >= c``;
* ``not: {tests}`` -- fails where all of the nested tests pass;
* ``any: [{tests}, {tests}, ...]`` -- passes where at least one nested set passes.

Frames (the scans lie or stand on a table, +z up, in arbitrary positions and headings):

* ``kind: scan`` -- the scan's own coordinates, unchanged;
* ``kind: table`` -- z is the scan's +z; x is horizontal: the principal axis of the area-weighted face
  centroids projected onto the xy plane, signed so that ``x . x_toward > 0`` (``x_toward`` is a scan-frame
  direction, required), or the given ``x_axis`` (a scan-frame direction, projected onto the xy plane);
  y = z cross x. The origin is the centre of the mesh's bounding box in the new x and y and the lowest
  vertex in z (the table), so heights are measured from the table.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import trimesh

from ccfg.kg.errors import CcfgError

__all__ = ["RuleError", "Frame", "scan_frame", "rule_mask", "label_faces", "check_spec", "TESTS"]

#: Test names a rule (or a nested test set) may use.
TESTS = ("box", "cylinder", "profile", "sphere", "plane", "facing", "not", "any")
_RULE_KEYS = {"part", "why"} | set(TESTS)
_SPEC_KEYS = {"category", "note", "caveat", "frame", "default", "rules", "absent"}
_AXES = {"x": 0, "y": 1, "z": 2}


class RuleError(CcfgError, ValueError):
    """Raised when a labelling spec is malformed."""


@dataclass(frozen=True)
class Frame:
    """A rigid frame: ``local = (scan - origin) @ axes.T`` (rows of ``axes`` are the frame's x, y, z)."""

    origin: np.ndarray
    axes: np.ndarray

    def to_local(self, points: np.ndarray) -> np.ndarray:
        return (np.asarray(points, dtype=np.float64) - self.origin) @ self.axes.T

    def dirs_to_local(self, dirs: np.ndarray) -> np.ndarray:
        return np.asarray(dirs, dtype=np.float64) @ self.axes.T


def _unit(v: Sequence[float], what: str) -> np.ndarray:
    a = np.asarray(v, dtype=np.float64).reshape(-1)
    if a.shape != (3,) or not np.all(np.isfinite(a)) or np.linalg.norm(a) < 1e-12:
        raise RuleError(f"{what} must be a non-zero [x, y, z] vector, got {v!r}")
    return a / np.linalg.norm(a)


def scan_frame(mesh: trimesh.Trimesh, spec: Mapping[str, Any] | None) -> Frame:
    """The frame ``spec`` (a ``frame:`` entry, see the module docstring) describes for ``mesh``."""
    spec = dict(spec or {"kind": "scan"})
    kind = spec.get("kind")
    if kind == "scan":
        if set(spec) - {"kind"}:
            raise RuleError(f"frame kind 'scan' takes no other keys, got {sorted(set(spec) - {'kind'})}")
        return Frame(np.zeros(3), np.eye(3))
    if kind != "table":
        raise RuleError(f"frame kind must be 'scan' or 'table', got {kind!r}")
    extra = set(spec) - {"kind", "x_toward", "x_axis"}
    if extra:
        raise RuleError(f"unknown frame keys {sorted(extra)}")
    if ("x_toward" in spec) == ("x_axis" in spec):
        raise RuleError("a 'table' frame needs exactly one of x_toward (principal axis, signed) or x_axis")
    z = np.array([0.0, 0.0, 1.0])
    if "x_axis" in spec:
        x = _unit(spec["x_axis"], "x_axis")
    else:
        hint = _unit(spec["x_toward"], "x_toward")
        c = np.asarray(mesh.triangles_center, dtype=np.float64)[:, :2]
        w = np.asarray(mesh.area_faces, dtype=np.float64)
        mu = (c * w[:, None]).sum(0) / w.sum()
        d = c - mu
        cov = (d * w[:, None]).T @ d / w.sum()
        evals, evecs = np.linalg.eigh(cov)
        x = np.array([evecs[0, 1], evecs[1, 1], 0.0])  # largest eigenvalue last
        hint_h = np.array([hint[0], hint[1], 0.0])
        if np.linalg.norm(hint_h) < 1e-9 or abs(float(x @ hint_h)) < 0.2 * np.linalg.norm(hint_h):
            raise RuleError(f"x_toward {list(spec['x_toward'])} is (nearly) perpendicular to the principal axis "
                            f"{np.round(x[:2], 3).tolist()}: it cannot fix the sign")
        if float(x @ hint_h) < 0:
            x = -x
    x = np.array([x[0], x[1], 0.0])
    if np.linalg.norm(x) < 1e-9:
        raise RuleError("x_axis must not be vertical")
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    axes = np.stack([x, y, z])
    v = np.asarray(mesh.vertices, dtype=np.float64) @ axes.T
    lo, hi = v.min(0), v.max(0)
    origin_local = np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, lo[2]])
    return Frame(origin_local @ axes, axes)


# ------------------------------------------------------------------------------------------ tests


def _range(val: Any, what: str) -> tuple[float, float]:
    if not isinstance(val, Sequence) or isinstance(val, str) or len(val) != 2:
        raise RuleError(f"{what} must be [lo, hi] (null for unbounded), got {val!r}")
    lo = -np.inf if val[0] is None else float(val[0])
    hi = np.inf if val[1] is None else float(val[1])
    if not lo <= hi:
        raise RuleError(f"{what}: lo {lo} > hi {hi}")
    return lo, hi


def _within(a: np.ndarray, rng: tuple[float, float]) -> np.ndarray:
    return (a >= rng[0]) & (a <= rng[1])


def _keys(d: Any, allowed: set[str], required: set[str], what: str) -> Mapping[str, Any]:
    if not isinstance(d, Mapping):
        raise RuleError(f"{what} must be a mapping, got {d!r}")
    extra, missing = set(d) - allowed, required - set(d)
    if extra:
        raise RuleError(f"{what}: unknown keys {sorted(extra)}")
    if missing:
        raise RuleError(f"{what}: missing keys {sorted(missing)}")
    return d


def _test_set(tests: Mapping[str, Any], p: np.ndarray, n: np.ndarray, what: str) -> np.ndarray:
    """AND of every test in ``tests`` (keys outside :data:`TESTS` are the caller's business)."""
    mask = np.ones(len(p), dtype=bool)
    used = [k for k in tests if k in TESTS]
    if not used:
        raise RuleError(f"{what}: no test (one of {', '.join(TESTS)})")
    for key in used:
        val = tests[key]
        w = f"{what}.{key}"
        if key == "box":
            d = _keys(val, set(_AXES), set(), w)
            if not d:
                raise RuleError(f"{w}: give at least one of x, y, z")
            for ax, rng in d.items():
                mask &= _within(p[:, _AXES[ax]], _range(rng, f"{w}.{ax}"))
        elif key == "cylinder":
            d = _keys(val, {"axis", "at", "r", "h"}, {"axis", "at", "r"}, w)
            if d["axis"] not in _AXES:
                raise RuleError(f"{w}.axis must be x, y or z, got {d['axis']!r}")
            k = _AXES[d["axis"]]
            others = [i for i in range(3) if i != k]
            at = np.asarray(d["at"], dtype=np.float64).reshape(-1)
            if at.shape != (2,):
                raise RuleError(f"{w}.at must be the two other coordinates [a, b], got {d['at']!r}")
            rad = np.linalg.norm(p[:, others] - at, axis=1)
            mask &= _within(rad, _range(d["r"], f"{w}.r"))
            if "h" in d:
                mask &= _within(p[:, k], _range(d["h"], f"{w}.h"))
        elif key == "profile":
            d = _keys(val, {"axis", "at", "radius", "offset", "h"}, {"axis", "at", "radius", "offset"}, w)
            if d["axis"] not in _AXES:
                raise RuleError(f"{w}.axis must be x, y or z, got {d['axis']!r}")
            k = _AXES[d["axis"]]
            others = [i for i in range(3) if i != k]
            at = np.asarray(d["at"], dtype=np.float64).reshape(-1)
            if at.shape != (2,):
                raise RuleError(f"{w}.at must be the two other coordinates [a, b], got {d['at']!r}")
            prof = np.asarray(d["radius"], dtype=np.float64)
            if prof.ndim != 2 or prof.shape[1] != 2 or len(prof) < 1 or np.any(np.diff(prof[:, 0]) <= 0):
                raise RuleError(f"{w}.radius must be [[h, r], ...] with h increasing, got {d['radius']!r}")
            rad = np.linalg.norm(p[:, others] - at, axis=1) - np.interp(p[:, k], prof[:, 0], prof[:, 1])
            mask &= _within(rad, _range(d["offset"], f"{w}.offset"))
            if "h" in d:
                mask &= _within(p[:, k], _range(d["h"], f"{w}.h"))
        elif key == "sphere":
            d = _keys(val, {"at", "r"}, {"at", "r"}, w)
            at = np.asarray(d["at"], dtype=np.float64).reshape(-1)
            if at.shape != (3,):
                raise RuleError(f"{w}.at must be [x, y, z], got {d['at']!r}")
            mask &= _within(np.linalg.norm(p - at, axis=1), _range(d["r"], f"{w}.r"))
        elif key == "plane":
            d = _keys(val, {"point", "normal"}, {"point", "normal"}, w)
            pt = np.asarray(d["point"], dtype=np.float64).reshape(-1)
            if pt.shape != (3,):
                raise RuleError(f"{w}.point must be [x, y, z], got {d['point']!r}")
            mask &= (p - pt) @ _unit(d["normal"], f"{w}.normal") >= 0.0
        elif key == "facing":
            d = _keys(val, {"dir", "min"}, {"dir", "min"}, w)
            mask &= n @ _unit(d["dir"], f"{w}.dir") >= float(d["min"])
        elif key == "not":
            mask &= ~_test_set(_keys(val, set(TESTS), set(), w), p, n, w)
        elif key == "any":
            if not isinstance(val, Sequence) or isinstance(val, str) or not val:
                raise RuleError(f"{w} must be a non-empty list of test sets")
            hit = np.zeros(len(p), dtype=bool)
            for i, sub in enumerate(val):
                hit |= _test_set(_keys(sub, set(TESTS), set(), f"{w}[{i}]"), p, n, f"{w}[{i}]")
            mask &= hit
    return mask


def rule_mask(rule: Mapping[str, Any], points: np.ndarray, normals: np.ndarray, what: str = "rule") -> np.ndarray:
    """Which of ``points`` (frame coordinates, with unit ``normals``) pass every test of ``rule``."""
    _keys(rule, _RULE_KEYS, {"part", "why"}, what)
    return _test_set(rule, np.asarray(points, dtype=np.float64), np.asarray(normals, dtype=np.float64), what)


def label_faces(mesh: trimesh.Trimesh, spec: Mapping[str, Any], part_names: Sequence[str],
                name: str = "scan") -> np.ndarray:
    """Part index (into ``part_names``) of every face of ``mesh``: the first rule whose tests the face's
    centroid passes, else the spec's ``default`` part."""
    errors = check_spec(spec, part_names, name)
    if errors:
        raise RuleError("; ".join(errors))
    frame = scan_frame(mesh, spec.get("frame"))
    p = frame.to_local(mesh.triangles_center)
    n = frame.dirs_to_local(mesh.face_normals)
    index = {nm: i for i, nm in enumerate(part_names)}
    out = np.full(len(p), index[spec["default"]], dtype=np.int64)
    free = np.ones(len(p), dtype=bool)
    for i, rule in enumerate(spec.get("rules") or []):
        hit = free & rule_mask(rule, p, n, f"{name} rule {i} ({rule['part']})")
        out[hit] = index[rule["part"]]
        free &= ~hit
    return out


def check_spec(spec: Any, part_names: Sequence[str], name: str = "scan") -> list[str]:
    """Every problem with a scan's spec that needs no mesh: unknown keys or parts, missing reasons,
    parts both labelled and declared absent. Empty when the spec is sound."""
    if not isinstance(spec, Mapping):
        return [f"{name}: spec must be a mapping"]
    errs = []
    extra = set(spec) - _SPEC_KEYS
    if extra:
        errs.append(f"{name}: unknown keys {sorted(extra)}")
    parts = set(part_names)
    default = spec.get("default")
    if default not in parts:
        errs.append(f"{name}: default {default!r} is not a part of the category {sorted(parts)}")
    rules = spec.get("rules") or []
    if not isinstance(rules, Sequence) or isinstance(rules, str):
        return errs + [f"{name}: rules must be a list"]
    used = {default}
    for i, rule in enumerate(rules):
        if not isinstance(rule, Mapping):
            errs.append(f"{name} rule {i}: must be a mapping")
            continue
        if rule.get("part") not in parts:
            errs.append(f"{name} rule {i}: part {rule.get('part')!r} is not a part of the category {sorted(parts)}")
        if not str(rule.get("why") or "").strip():
            errs.append(f"{name} rule {i}: needs a 'why' saying what it captures")
        extra = set(rule) - _RULE_KEYS
        if extra:
            errs.append(f"{name} rule {i}: unknown keys {sorted(extra)}")
        if not set(rule) & set(TESTS):
            errs.append(f"{name} rule {i}: no test (one of {', '.join(TESTS)})")
        used.add(rule.get("part"))
    absent = spec.get("absent") or {}
    if not isinstance(absent, Mapping):
        errs.append(f"{name}: absent must map part -> reason")
        absent = {}
    for part, why in absent.items():
        if part not in parts:
            errs.append(f"{name}: absent part {part!r} is not a part of the category")
        if part in used:
            errs.append(f"{name}: part {part!r} is declared absent but a rule or the default labels it")
        if not str(why or "").strip():
            errs.append(f"{name}: absent part {part!r} needs a reason")
    return errs
