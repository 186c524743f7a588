"""The nearest-sample grid of an object model: every channel's table is the exact nearest sample of its
subset at every node (where the build takes the shortcut of the all-samples neighbour, too)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from ccfg.kg.catalog.shapes import generate
from ccfg.kg.ontology import default_ontology
from ccfg.kg.touch_code import HAND_PARTS
from ccfg.synthesis.object_model import REPEL_EXCLUSION_M, ObjectModel


@pytest.fixture(scope="module")
def drill() -> ObjectModel:
    cat = default_ontology().categories["drill"]
    return ObjectModel.from_mesh(generate("drill", 0).mesh, [p.touch_code for p in cat.parts], n_points=512)


def _nodes(field) -> np.ndarray:
    lo = field.lo.numpy().astype(np.float64)
    axes = [lo[k] + field.cell * np.arange(field.dims[k]) for k in range(3)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)


def test_every_channel_holds_the_exact_nearest_sample_of_its_subset(drill):
    field = drill.field(cell=0.008)
    nodes = _nodes(field)
    pts = drill.points.numpy().astype(np.float64)
    table = field.table.numpy().reshape(len(field.channel_names), -1)
    attract, repel = (m.numpy() for m in drill.masks(REPEL_EXCLUSION_M))
    d_all, _ = cKDTree(pts).query(nodes)
    near = d_all <= REPEL_EXCLUSION_M + 2.0 * field.cell
    assert field.channel_names[0] == "all"
    checked = 0
    for c, name in enumerate(field.channel_names):
        if c == 0:
            subset = np.ones(len(pts), bool)
        else:
            kind, link = name.split(":")
            subset = (attract if kind == "attract" else repel)[HAND_PARTS.index(link)]
        got = np.linalg.norm(nodes - pts[table[c]], axis=1)
        exact, _ = cKDTree(pts[subset]).query(nodes)
        assert subset[table[c]].all() or name.startswith("repel")  # an attraction entry lies in its region
        where = near if name.startswith("repel") else np.ones(len(nodes), bool)
        # the repulsion sets only matter within their margin; beyond it the all-samples entry stands
        np.testing.assert_allclose(got[where], exact[where], rtol=0, atol=1e-9)
        assert subset[table[c][where]].all()
        checked += 1
    assert checked >= 4  # all, and at least thumb/index attraction and a repulsion set (a drill has several)
