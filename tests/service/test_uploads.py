"""JSON point clouds: normals that give no direction (zero length) are refused like non-finite ones."""

from __future__ import annotations

import numpy as np
import pytest

from ccfg.service.problems import Problem
from ccfg.service.settings import Settings
from ccfg.service.uploads import parse_points

SETTINGS = Settings(home="/nonexistent", database_url="sqlite://")


def _cloud(n: int = 32) -> tuple[list, list]:
    rng = np.random.default_rng(0)
    points = rng.normal(size=(n, 3)) * 0.05
    normals = points / np.linalg.norm(points, axis=1, keepdims=True)
    return points.tolist(), normals.tolist()


def test_unit_and_unnormalised_normals_are_taken():
    points, normals = _cloud()
    _, got = parse_points({"points": points, "normals": (np.asarray(normals) * 3).tolist()}, SETTINGS)
    assert got is not None and got.shape == (32, 3)


@pytest.mark.parametrize("bad, words", [
    ({3: [0.0, 0.0, 0.0]}, "1 of 32 are zero (the first is row 3)"),
    ({5: [0.0, 0.0, 0.0], 9: [0.0, 0.0, 1e-12]}, "2 of 32 are zero (the first is row 5)"),
])
def test_zero_length_normals_are_422(bad, words):
    points, normals = _cloud()
    for row, value in bad.items():
        normals[row] = value
    with pytest.raises(Problem) as exc:
        parse_points({"points": points, "normals": normals}, SETTINGS)
    assert exc.value.status == 422 and exc.value.detail == f"normals must have a length: {words}"


def test_no_normals_is_fine():
    points, _ = _cloud()
    assert parse_points({"points": points}, SETTINGS)[1] is None
