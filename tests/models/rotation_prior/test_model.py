"""Rotation prior: candidate rotations, learning a synthetic task, checkpoints, the train CLI."""

from __future__ import annotations

import json
from itertools import product
from pathlib import Path

import numpy as np
import pytest
import torch
from typer.testing import CliRunner

from ccfg.kg.mesh.sampling import farthest_point_order, save_samples
from ccfg.kg.ontology import default_ontology
from ccfg.models.rotation_prior.model import (
    N_CANDIDATES,
    RotationPrior,
    RotationPriorConfig,
    RotationPriorError,
    candidate_index,
    candidate_rotations,
    touch_bits,
)
from ccfg.models.rotation_prior.train import (
    Origin,
    TrainConfig,
    load_labels,
    sidecar_path,
    soft_targets,
    split_keys,
    train_rotation_prior,
)
from ccfg.service.cli import app

torch.set_num_threads(1)
AXES = np.eye(3)
TOUCH = 0b1000  # index distal
SMALL = dict(n_points=128, point_hidden=(32, 64), feature_dim=64, head_hidden=(64, 64), dropout=0.0)


# ------------------------------------------------------------------------ candidate rotations


def test_candidates_are_the_24_proper_rotations_of_the_cube():
    r = candidate_rotations()
    assert r.shape == (24, 3, 3)
    assert np.allclose(r @ r.transpose(0, 2, 1), np.eye(3))
    assert np.allclose(np.linalg.det(r), 1.0)
    assert len({m.tobytes() for m in r}) == 24
    assert set(np.unique(r)) <= {-1.0, 0.0, 1.0}


def test_candidate_convention():
    r = candidate_rotations()
    approach = [AXES[0], AXES[1], AXES[2], -AXES[0], -AXES[1], -AXES[2]]
    for k in range(24):
        a, roll = divmod(k, 4)
        assert candidate_index(a, roll) == k
        # palm normal (palm -y) points along -approach: the hand faces the object from that side
        assert np.allclose(r[k] @ [0, -1, 0], -approach[a])
        # fingers (palm +z) perpendicular to the approach; thumb side completes a right-handed frame
        assert abs(r[k][:, 2] @ approach[a]) == 0
        assert np.allclose(np.cross(r[k][:, 1], r[k][:, 2]), r[k][:, 0])
    # roll 0 fingers: +x -> +y, +y -> +z, +z -> +x; each roll step is +90 deg about the approach axis
    assert np.allclose(r[0][:, 2], [0, 1, 0]) and np.allclose(r[4][:, 2], [0, 0, 1])
    assert np.allclose(r[8][:, 2], [1, 0, 0]) and np.allclose(r[12][:, 2], [0, 1, 0])
    for a in range(6):
        fingers = [r[4 * a + q][:, 2] for q in range(4)]
        for q in range(4):
            assert np.allclose(np.cross(approach[a], fingers[q]), fingers[(q + 1) % 4])
        assert len({tuple(f) for f in fingers}) == 4


def test_touch_bits_accepts_codes_or_bits():
    codes = np.array([0, 1, 0b1000, 0xFFFF], dtype=np.uint16)
    b = touch_bits(codes)
    assert b.shape == (4, 16) and b.dtype == np.float32
    assert b[2, 3] == 1 and b[2].sum() == 1 and b[3].sum() == 16
    assert np.array_equal(touch_bits(b), b)
    with pytest.raises(RotationPriorError):
        touch_bits(np.zeros((4, 3)))


# ---------------------------------------------------------------------------- synthetic data


def _box(rng: np.random.Generator, axis: int, end: int, n: int = 512) -> dict[str, np.ndarray]:
    """Surface points of a box elongated along ``axis``; the ``end`` (+1/-1) quarter is touched."""
    half = rng.uniform(0.015, 0.03, 3)
    half[axis] = rng.uniform(0.08, 0.12)
    face = rng.integers(0, 6, 4 * n)
    u = rng.uniform(-1, 1, (4 * n, 3))
    u[np.arange(4 * n), face % 3] = np.where(face < 3, 1.0, -1.0)
    xyz = u * half + rng.uniform(-0.01, 0.01, 3)
    normal = np.zeros_like(xyz)
    normal[np.arange(4 * n), face % 3] = np.where(face < 3, 1.0, -1.0)
    order = farthest_point_order(xyz, n)
    xyz, normal = xyz[order], normal[order]
    rel = (xyz[:, axis] - xyz[:, axis].mean()) * end
    code = np.where(rel > 0.5 * half[axis], TOUCH, 0).astype(np.uint16)
    return {"xyz": xyz.astype(np.float32), "normal": normal.astype(np.float32),
            "part": (code > 0).astype(np.int16), "touch_code": code}


def _label(axis: int, end: int) -> int:
    """Approach from the next axis' + side, fingers toward the touched end: 6 distinct candidates."""
    r = candidate_rotations()
    app = AXES[(axis + 1) % 3]
    for k in range(N_CANDIDATES):
        if np.allclose(r[k][:, 1], app) and np.allclose(r[k][:, 2], end * AXES[axis]):
            return k
    raise AssertionError


def _write_dataset(root: Path, n: int, seed: int = 0) -> Path:
    rng = np.random.default_rng(seed)
    lines = []
    grasp_types = list(default_ontology().grasp_types)
    classes = list(product(range(3), (1, -1)))
    for i in range(n):
        axis, end = classes[i % len(classes)]
        key = f"box/{i:04d}"
        path = root / "samples" / f"{i:04d}.npz"
        save_samples(path, _box(rng, axis, end))
        best = _label(axis, end)
        energies = list(rng.uniform(1.0, 2.0, N_CANDIDATES))
        energies[best] = 0.1
        energies[int(rng.integers(N_CANDIDATES))] = None if rng.random() < 0.5 else energies[best] + 0.5
        energies[best] = 0.1
        success = [bool(e is not None and e < 1.5) for e in energies]
        lines.append(json.dumps({"key": key, "category": "box", "grasp_type": grasp_types[(i // 6) % 3],
                                 "best": best, "energies": energies, "success": success,
                                 "heuristic_order": [int(k) for k in rng.permutation(N_CANDIDATES)],
                                 "samples": f"samples/{i:04d}.npz"}))
    labels = root / "labels.jsonl"
    labels.write_text("\n".join(lines) + "\n")
    return labels


# ------------------------------------------------------------------------------------ targets


def test_soft_targets_mask_nulls_and_follow_energies():
    e = np.full((3, 24), np.nan)
    e[0, :] = np.linspace(1, 3, 24)
    e[0, 5] = 0.5
    e[1, 2], e[1, 7] = 1.0, 1.0  # two equal, rest null
    t = soft_targets(e, np.array([5, 2, 9]), tau=0.1)
    assert np.allclose(t.sum(1), 1)
    assert t[0].argmax() == 5 and t[0, 5] > 0.9
    assert np.allclose(t[1, [2, 7]], 0.5) and t[1].sum() == pytest.approx(1)
    assert t[2, 9] == 1  # all null: one-hot best


def test_split_is_deterministic_and_order_free():
    keys = [f"hammer/{i:04d}" for i in range(200)]
    tr, va = split_keys(keys, 0.2)
    assert sorted(tr + va) == list(range(200)) and 20 < len(va) < 60
    tr2, va2 = split_keys(keys[::-1], 0.2)
    assert {keys[::-1][i] for i in va2} == {keys[i] for i in va}
    assert split_keys(["a/1"], 0.2) == ([0], [0])
    tr3, va3 = split_keys(["a/1", "a/2"], 0.2)
    assert len(tr3) == 1 and len(va3) == 1


# ------------------------------------------------------------------------------ learning


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    root = tmp_path_factory.mktemp("rp")
    labels = _write_dataset(root, 60)
    out = root / "prior.pt"
    side = train_rotation_prior(labels, out, Origin("fp-test"), RotationPriorConfig(**SMALL),
                                TrainConfig(epochs=60, batch_size=16, lr=3e-3, patience=60, seed=0))
    return root, labels, out, side


def test_learns_geometry_and_touch_code(trained):
    root, labels, out, side = trained
    m = side["metrics"]
    assert m["n_val"] >= 8
    assert m["val_top1"] >= 0.8, m
    assert m["val_top3"] >= m["val_top1"]
    assert m["train_top1"] >= 0.9


def test_first_pick_success_rates(trained):
    m = trained[3]["metrics"]
    assert 0 < m["val_any_success"] <= 1
    for source in ("val_prior", "val_heuristic", "val_frequency"):
        at = m[source]
        assert 0 <= at["success_at_1"] <= at["success_at_4"] <= at["success_at_8"] <= m["val_any_success"]
    # the best candidate always succeeds here, and the prior learned it: its first pick beats a random order's
    assert m["val_prior"]["success_at_1"] > m["val_heuristic"]["success_at_1"]


def test_prediction_follows_the_touch_code(trained):
    """Fresh boxes: moving the touch code to the other end moves the fingers to the other end."""
    prior = RotationPrior.load(trained[2])
    rng = np.random.default_rng(123)
    for axis in range(3):
        s = _box(rng, axis, 1)
        flipped = np.zeros_like(s["touch_code"])
        rel = s["xyz"][:, axis] - s["xyz"][:, axis].mean()
        flipped[rel < -0.5 * np.abs(rel).max()] = TOUCH
        assert prior.rank(s["xyz"], s["touch_code"], "hammer")[0][0] == _label(axis, 1)
        assert prior.rank(s["xyz"], flipped, "hammer")[0][0] == _label(axis, -1)


def test_checkpoint_round_trip(trained):
    root, labels, out, side = trained
    prior = RotationPrior.load(out)
    assert prior.catalog_fingerprint == "fp-test"
    assert prior.info["metrics"]["val_top1"] == side["metrics"]["val_top1"]
    s = np.load(root / "samples" / "0000.npz")
    order, probs = prior.rank(s["xyz"], s["touch_code"], "hammer")
    assert sorted(order) == list(range(24)) and probs.shape == (24,)
    assert probs.sum() == pytest.approx(1) and np.all(np.diff(probs[order]) <= 0)
    again = RotationPrior.load(out)
    order2, probs2 = again.rank(s["xyz"], touch_bits(s["touch_code"]), "hammer")
    assert order2 == order and np.array_equal(probs2, probs)
    assert order[0] == _label(0, 1)  # object 0 is class (x, +1)
    with pytest.raises(RotationPriorError, match="grasp type"):
        prior.rank(s["xyz"], s["touch_code"], "spoon")


def test_sidecar(trained):
    _, _, out, side = trained
    data = json.loads(sidecar_path(out).read_text())
    assert data["catalog_fingerprint"] == "fp-test"
    assert data["metrics"]["val_top1"] == side["metrics"]["val_top1"]
    import hashlib
    assert data["sha256"] == hashlib.sha256(out.read_bytes()).hexdigest()


def test_load_refuses_other_files(tmp_path):
    f = tmp_path / "x.pt"
    torch.save({"format": "something"}, f)
    with pytest.raises(RotationPriorError, match="not a rotation-prior checkpoint"):
        RotationPrior.load(f)
    with pytest.raises(RotationPriorError, match="not found"):
        RotationPrior.load(tmp_path / "missing.pt")


# ------------------------------------------------------------------------------- labels, CLI


def test_duplicate_key_keeps_last_line(tmp_path):
    labels = _write_dataset(tmp_path, 2)
    lines = labels.read_text().splitlines()
    d = json.loads(lines[0])
    d["best"] = 3
    labels.write_text("\n".join([*lines, "", json.dumps(d)]) + "\n")
    recs = load_labels(labels)
    assert [r.key for r in recs] == ["box/0001", "box/0000"] and recs[1].best == 3 and recs[1].line == 4


# ------------------------------------------------- the command line (ccfg train rotation-prior)


@pytest.mark.parametrize(("mutate", "message"), [
    (lambda ls: ls[:2] + ['{"key": "box/9", "best": ', *ls[2:]], "line 3: not valid JSON"),
    (lambda ls: ls[:1] + [json.dumps({**json.loads(ls[1]), "best": 24})], "line 2: 'best' must be"),
    (lambda ls: ls + [ls[0].replace('"grasp_type": "hammer"', '"grasp_type": "spoon"')], "line 5: unknown grasp_type"),
    (lambda ls: [ls[0].replace("samples/0000.npz", "samples/nope.npz")], "line 1: sample cache of box/0000 not found"),
    (lambda ls: [], "has no labels"),
    (lambda ls: [json.dumps({**json.loads(ls[0]), "success": [True] * 3})], "line 1: 'success' must be"),
    (lambda ls: [json.dumps({**json.loads(ls[0]), "heuristic_order": [0] * 24})], "line 1: 'heuristic_order'"),
])
def test_cli_malformed_labels_is_one_line_error(tmp_path, mutate, message):
    labels = _write_dataset(tmp_path, 4)
    labels.write_text("\n".join(mutate(labels.read_text().splitlines())) + "\n")
    r = CliRunner().invoke(app, ["train", "rotation-prior", "--labels", str(labels), "--out", str(tmp_path / "p.pt"),
                                                "--fingerprint", "x", "--quiet"])
    assert r.exit_code == 1, r.output
    assert r.stderr.startswith("error: ") and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert message in r.stderr
    assert "Traceback" not in r.output and not (tmp_path / "p.pt").exists()


def test_cli_missing_labels_file(tmp_path):
    r = CliRunner().invoke(app, ["train", "rotation-prior", "--labels", str(tmp_path / "none.jsonl"),
                                                "--out", str(tmp_path / "p.pt"), "--fingerprint", "x"])
    assert r.exit_code == 1 and r.stderr.strip() == f"error: labels file not found: {tmp_path / 'none.jsonl'}"


def test_cli_train_writes_checkpoint_and_sidecar(tmp_path):
    labels = _write_dataset(tmp_path, 8)
    out = tmp_path / "w" / "prior.pt"
    r = CliRunner().invoke(app, ["train", "rotation-prior", "--labels", str(labels), "--out", str(out),
                                                "--fingerprint", "abc123", "--epochs", "2", "--seed", "1",
                                                "--points", "64", "--batch-size", "4", "--threads", "1"])
    assert r.exit_code == 0, r.output
    assert "rotation prior: val top-1" in r.stdout
    side = json.loads((tmp_path / "w" / "prior.json").read_text())
    assert side["catalog_fingerprint"] == "abc123" and side["train"]["seed"] == 1
    assert side["metrics"]["epochs_run"] == 2 and side["metrics"]["n_train"] + side["metrics"]["n_val"] == 8
    prior = RotationPrior.load(out)
    assert prior.config.n_points == 64 and prior.info["train"]["epochs"] == 2
