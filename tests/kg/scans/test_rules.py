"""The frame and rule machinery of the scan labels, on small made-up meshes (no scans needed)."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from ccfg.kg.scans.rules import RuleError, check_spec, label_faces, rule_mask, scan_frame

PARTS = ["head", "handle", "switch"]


def _bar(length: float = 0.2, angle_deg: float = 30.0) -> trimesh.Trimesh:
    """A 20 x 2 x 1 cm box lying on the table (z from 0), long axis turned ``angle_deg`` about z."""
    box = trimesh.creation.box((length, 0.02, 0.01)).subdivide_to_size(0.004)
    box.apply_translation((0.05, -0.03, 0.005 + 0.2))  # off-centre and above: the frame must undo both
    box.apply_transform(trimesh.transformations.rotation_matrix(np.radians(angle_deg), (0, 0, 1)))
    box.apply_translation((0, 0, -0.2))
    return box


def test_table_frame_puts_the_long_axis_on_x_signed_by_the_hint() -> None:
    mesh = _bar()
    a = np.radians(30.0)
    for hint, sign in (([1, 0, 0], 1.0), ([-1, 0, 0], -1.0), ([0, 1, 0], 1.0)):
        fr = scan_frame(mesh, {"kind": "table", "x_toward": hint})
        assert np.allclose(fr.axes[0], sign * np.array([np.cos(a), np.sin(a), 0.0]), atol=1e-6)
        assert np.allclose(fr.axes[2], [0, 0, 1])
        assert np.linalg.det(fr.axes) == pytest.approx(1.0)
        local = fr.to_local(mesh.vertices)
        assert np.allclose(local.min(0), [-0.1, -0.01, 0.0], atol=1e-9)
        assert np.allclose(local.max(0), [0.1, 0.01, 0.01], atol=1e-9)


def test_table_frame_with_a_given_axis_and_the_scan_frame() -> None:
    mesh = _bar(angle_deg=0.0)
    fr = scan_frame(mesh, {"kind": "table", "x_axis": [0, -1, 0]})
    assert np.allclose(fr.axes, [[0, -1, 0], [1, 0, 0], [0, 0, 1]])
    assert np.allclose(scan_frame(mesh, {"kind": "scan"}).to_local(mesh.vertices), mesh.vertices)


@pytest.mark.parametrize(
    "spec, message",
    [
        ({"kind": "table", "x_toward": [-0.5, 0.866, 0]}, "perpendicular"),
        ({"kind": "table"}, "exactly one of"),
        ({"kind": "table", "x_axis": [0, 0, 1]}, "vertical"),
        ({"kind": "pca"}, "'scan' or 'table'"),
        ({"kind": "scan", "x_axis": [1, 0, 0]}, "no other keys"),
    ],
)
def test_bad_frames_are_refused(spec: dict, message: str) -> None:
    with pytest.raises(RuleError, match=message):
        scan_frame(_bar(), spec)


def test_each_test_kind() -> None:
    p = np.array([[0.0, 0.0, 0.0], [0.05, 0.0, 0.0], [0.0, 0.05, 0.02], [-0.05, 0.0, 0.1]])
    n = np.array([[0, 0, 1.0], [1.0, 0, 0], [0, 1.0, 0], [0, 0, -1.0]])

    def hits(**tests) -> list[int]:
        return np.flatnonzero(rule_mask({"part": "head", "why": "test", **tests}, p, n)).tolist()

    assert hits(box={"x": [0.01, None]}) == [1]
    assert hits(box={"x": [None, 0.0], "z": [0.0, 0.05]}) == [0, 2]
    assert hits(cylinder={"axis": "z", "at": [0, 0], "r": [0.04, None]}) == [1, 2, 3]
    assert hits(cylinder={"axis": "z", "at": [0, 0], "r": [0.04, None], "h": [None, 0.05]}) == [1, 2]
    assert hits(cylinder={"axis": "x", "at": [0, 0], "r": [None, 0.01]}) == [0, 1]
    # radius 0.03 at h=0 growing to 0.07 at h=0.1: the points at r=0.05 are outside it low, inside high
    prof = {"axis": "z", "at": [0, 0], "radius": [[0.0, 0.03], [0.1, 0.07]]}
    assert hits(profile={**prof, "offset": [0.0, None]}) == [1, 2]
    assert hits(profile={**prof, "offset": [None, 0.0]}) == [0, 3]
    assert hits(sphere={"at": [0, 0, 0], "r": [None, 0.051]}) == [0, 1]
    assert hits(plane={"point": [0, 0, 0.01], "normal": [0, 0, 1]}) == [2, 3]
    assert hits(facing={"dir": [0, 0, 2], "min": 0.5}) == [0]
    assert hits(**{"not": {"box": {"x": [0.01, None]}}}) == [0, 2, 3]
    assert hits(**{"any": [{"box": {"x": [0.01, None]}}, {"box": {"z": [0.05, None]}}]}) == [1, 3]
    assert hits(box={"x": [None, 0.0]}, facing={"dir": [0, 1, 0], "min": 0.9}) == [2]


@pytest.mark.parametrize(
    "tests, message",
    [
        ({"box": {"w": [0, 1]}}, "unknown keys"),
        ({"box": {"x": [1, 0]}}, "lo 1.0 > hi 0.0"),
        ({"box": {"x": 0.1}}, r"\[lo, hi\]"),
        ({"cylinder": {"axis": "q", "at": [0, 0], "r": [0, 1]}}, "axis must be"),
        ({"profile": {"axis": "z", "at": [0, 0], "radius": [[0.1, 0.01], [0.0, 0.02]], "offset": [0, None]}},
         "h increasing"),
        ({"any": []}, "non-empty list"),
        ({}, "no test"),
    ],
)
def test_malformed_tests_are_refused(tests: dict, message: str) -> None:
    with pytest.raises(RuleError, match=message):
        rule_mask({"part": "head", "why": "test", **tests}, np.zeros((2, 3)), np.zeros((2, 3)))


def test_first_matching_rule_wins_and_the_default_takes_the_rest() -> None:
    mesh = _bar(angle_deg=0.0)
    spec = {
        "frame": {"kind": "table", "x_toward": [1, 0, 0]},
        "default": "handle",
        "rules": [
            {"part": "head", "why": "the far fifth", "box": {"x": [0.06, None]}},
            {"part": "switch", "why": "never wins over head", "box": {"x": [0.06, None]}},
            {"part": "switch", "why": "a band near the middle", "box": {"x": [-0.01, 0.01]}},
        ],
    }
    fp = label_faces(mesh, spec, PARTS)
    x = scan_frame(mesh, spec["frame"]).to_local(mesh.triangles_center)[:, 0]
    assert np.array_equal(fp == 0, x >= 0.06)
    assert np.array_equal(fp == 2, (x >= -0.01) & (x <= 0.01))
    assert np.array_equal(fp == 1, ~((x >= 0.06) | ((x >= -0.01) & (x <= 0.01))))
    assert np.array_equal(fp, label_faces(mesh, spec, PARTS))


def test_check_spec_names_every_problem() -> None:
    spec = {
        "default": "blade",
        "rules": [{"part": "trigger", "box": {"x": [0, 1]}}, {"part": "head", "why": "ok", "colour": "red"}],
        "absent": {"head": "gone", "switch": ""},
        "extra": 1,
    }
    errs = " | ".join(check_spec(spec, PARTS, "toy"))
    for piece in ("unknown keys ['extra']", "default 'blade'", "rule 0: part 'trigger'", "rule 0: needs a 'why'",
                  "rule 1: unknown keys ['colour']", "rule 1: no test", "'head' is declared absent",
                  "absent part 'switch' needs a reason"):
        assert piece in errs
    with pytest.raises(RuleError, match="not a part of the category"):
        label_faces(_bar(), spec, PARTS)
