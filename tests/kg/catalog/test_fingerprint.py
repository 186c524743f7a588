"""The content fingerprint: blind to last-bit noise, not to real changes; one value across SIMD/BLAS paths."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest
import sqlalchemy as sa
import trimesh

from ccfg.kg import store
from ccfg.kg.catalog.build import FINGERPRINT_META, CatalogError, Made, Task, insert_object, update_fingerprint
from ccfg.kg.catalog.fingerprint import catalog_fingerprint, object_digest
from ccfg.kg.catalog.shapes import generate
from ccfg.kg.mesh.labelled import LabelledMesh, read_ply
from ccfg.kg.store import db

PARAMS = {"seed": 0, "scale": 0.02, "generator_version": 2}


@pytest.fixture(scope="module")
def mug() -> LabelledMesh:
    return generate("mug", 0).mesh


def _with_vertices(lm: LabelledMesh, v: np.ndarray) -> LabelledMesh:
    return LabelledMesh(trimesh.Trimesh(v, lm.mesh.faces, process=False), lm.face_part.copy(), list(lm.part_names))


def _far_from_rounding_boundary(x: float) -> bool:
    frac = x * 1e6 - np.floor(x * 1e6)
    return abs(frac - 0.5) > 1e-6


def test_one_ulp_keeps_the_digest_and_the_fingerprint(mug):
    v = np.array(mug.mesh.vertices, dtype=np.float64)
    i = next(i for i in range(len(v)) if _far_from_rounding_boundary(v[i, 0]))
    w = v.copy()
    w[i, 0] = np.nextafter(w[i, 0], np.inf)
    other = _with_vertices(mug, w)
    assert other.sha256() != mug.sha256()  # the PLY bytes see the ulp ...
    assert object_digest("mug/0000", other) == object_digest("mug/0000", mug)  # ... the content digest does not
    assert (catalog_fingerprint([object_digest("mug/0000", other)], PARAMS)
            == catalog_fingerprint([object_digest("mug/0000", mug)], PARAMS))


def test_a_tenth_of_a_millimetre_changes_it(mug):
    v = np.array(mug.mesh.vertices, dtype=np.float64)
    v[7, 2] += 1e-4
    assert object_digest("mug/0000", _with_vertices(mug, v)) != object_digest("mug/0000", mug)


def test_labels_faces_part_names_and_key_count(mug):
    base = object_digest("mug/0000", mug)
    relabelled = _with_vertices(mug, mug.mesh.vertices)
    relabelled.face_part[0] = (relabelled.face_part[0] + 1) % len(mug.part_names)
    assert object_digest("mug/0000", relabelled) != base
    faces = np.array(mug.mesh.faces)
    faces[0] = faces[0][[1, 2, 0]]  # same triangle, other first vertex: a different face list
    turned = LabelledMesh(trimesh.Trimesh(mug.mesh.vertices, faces, process=False), mug.face_part, mug.part_names)
    assert object_digest("mug/0000", turned) != base
    renamed = LabelledMesh(mug.mesh, mug.face_part, [f"{n}_x" for n in mug.part_names])
    assert object_digest("mug/0000", renamed) != base
    assert object_digest("mug/0001", mug) != base


def test_catalog_fingerprint_shape_order_and_params(mug):
    digests = [object_digest(f"mug/{i:04d}", mug) for i in range(3)]
    fp = catalog_fingerprint(digests, PARAMS)
    assert set(fp) == {"seed", "scale", "generator_version", "objects", "sha256"} and fp["objects"] == 3
    assert len(fp["sha256"]) == 64 and fp["seed"] == 0
    assert catalog_fingerprint(digests[::-1], PARAMS) == fp
    assert catalog_fingerprint(digests, PARAMS | {"generator_version": 3})["sha256"] != fp["sha256"]
    assert catalog_fingerprint(digests[:2], PARAMS)["sha256"] != fp["sha256"]


def test_digest_survives_the_ply_round_trip(mug, tmp_path):
    path = tmp_path / "mug.ply"
    mug.write_ply(path)
    assert object_digest("mug/0000", read_ply(path)) == object_digest("mug/0000", mug)


def test_store_keeps_the_digest_and_old_rows_are_filled_in(tmp_path, make_store, mug):
    engine = make_store(tmp_path)
    rel = "catalog/meshes/mug/0000.ply"
    (tmp_path / rel).parent.mkdir(parents=True)
    sha = mug.write_ply(tmp_path / rel)
    digest = object_digest("mug/0000", mug)
    with db.session_scope(engine) as s:
        insert_object(s, Made(Task("mug/0000", "mug", "train", 1), rel, sha, {}, [("body", 1, 1, 1.0)], digest))
        fp = update_fingerprint(s, PARAMS)
    assert fp == catalog_fingerprint([digest], PARAMS)
    with db.session_scope(engine) as s:
        assert store.get_meta(s, FINGERPRINT_META) == fp
        s.execute(sa.update(store.Object).values(content_sha256=None))  # a row from before migration 0002
    with db.session_scope(engine) as s, pytest.raises(CatalogError, match="no content digest"):
        update_fingerprint(s, PARAMS)
    with db.session_scope(engine) as s:
        assert update_fingerprint(s, PARAMS, tmp_path) == fp
    with db.session_scope(engine) as s:
        assert s.scalar(sa.select(store.Object.content_sha256)) == digest


# ------------------------------------------------------------------ across numpy SIMD and OpenBLAS paths

#: One object each of categories whose first object changed bytes under NPY_DISABLE_CPU_FEATURES=X86_V4
#: and OPENBLAS_CORETYPE=Haswell before the numerics pin (all seven generator modules; spoon for tableware).
SENSITIVE = ["drill", "glue_gun", "self_opening_pliers", "ladle", "spoon", "bottle", "trigger_sprayer", "mouse",
             "hair_dryer", "electric_shaver", "hairbrush", "scratcher", "stapler", "usb_drive"]

BUILD = r"""
import hashlib, json, sys
from pathlib import Path
import sqlalchemy as sa
from ccfg.kg import store
from ccfg.kg.catalog import build as B
from ccfg.kg.mesh.sampling import load_samples
from ccfg.kg.ontology import default_ontology
from ccfg.kg.ontology.sync import load_into
from ccfg.kg.store import db
home = Path(sys.argv[1])
url = f"sqlite:///{home / 'ccfg.sqlite'}"
db.upgrade(url)
engine = db.make_engine(url)
with db.session_scope(engine) as s:
    load_into(s, default_ontology())
full_plan = B.plan_tasks
categories = set(sys.argv[2].split(","))
def first_of_each(onto, seed=0, scale=1.0):
    out, seen = [], set()
    for t in full_plan(onto, seed, scale):
        if t.category in categories and t.category not in seen:
            seen.add(t.category)
            out.append(t)
    return out
B.plan_tasks = first_of_each
fp = B.build_catalog(engine, home, seed=0, scale=0.02, workers=1)
with db.session_scope(engine) as s:
    rows = s.execute(sa.select(store.Object.key, store.Object.mesh_sha256)).all()
samples = {}
for key, _ in rows:
    z = load_samples(B.samples_path(home, key))
    samples[key] = hashlib.sha256(b"".join(z[k].tobytes() for k in sorted(z))).hexdigest()
print(json.dumps({"fingerprint": fp, "mesh": dict(rows), "samples": samples}))
"""


def other_cpu_environment() -> dict[str, str]:
    """Environment variables that make numpy and OpenBLAS take the paths of a lesser CPU: numpy's
    widest dispatch targets this machine has switched off (X86_V4 and up on AVX-512, X86_V3 on an AVX2
    machine), and OpenBLAS's Haswell kernel where the CPU can run it."""
    from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__

    have = [t for t in __cpu_dispatch__ if __cpu_features__.get(t)]
    off = have[1:] if len(have) > 1 else have
    env = {"NPY_DISABLE_CPU_FEATURES": " ".join(off)} if off else {}
    if __cpu_features__.get("AVX2") and __cpu_features__.get("FMA3"):
        env["OPENBLAS_CORETYPE"] = "Haswell"
    return env


def _start(home, extra: dict[str, str]) -> subprocess.Popen:
    home.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("NPY_DISABLE_CPU_FEATURES", "OPENBLAS_CORETYPE")}
    env |= {"CCFG_HOME": str(home)} | extra
    env.pop("CCFG_DATABASE_URL", None)
    return subprocess.Popen([sys.executable, "-c", BUILD, str(home), ",".join(SENSITIVE)], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _result(proc: subprocess.Popen) -> dict:
    out, err = proc.communicate(timeout=600)
    assert proc.returncode == 0, err[-3000:]
    return json.loads(out.strip().splitlines()[-1])


def test_one_fingerprint_and_the_same_bytes_on_other_simd_and_blas_paths(tmp_path):
    """A small catalog built plainly and as on a CPU without this one's widest SIMD paths."""
    other_env = other_cpu_environment()
    procs = [_start(tmp_path / "plain", {}), _start(tmp_path / "other", other_env)]  # side by side
    plain, other = (_result(p) for p in procs)
    assert plain["fingerprint"]["objects"] == len(SENSITIVE)
    assert other["fingerprint"] == plain["fingerprint"], other_env
    assert other["mesh"] == plain["mesh"], other_env  # the numerics pin: even the PLY bytes agree
    assert other["samples"] == plain["samples"], other_env
