"""A tiny store for the transfer tests: a few generated objects of related categories, and models
trained on it by ``ccfg train --quick`` (session-scoped: built once, ~1 min)."""

from __future__ import annotations

from contextlib import contextmanager
from pathlib import Path

import pytest
import torch

from ccfg.kg.catalog.build import Task, insert_object, make, object_seed, update_fingerprint
from ccfg.kg.store import db

#: category -> (train objects, test objects). Seen: hammer, axe, electric_shaver, microphone, mug;
#: unseen (test only): mallet, flashlight.
TINY = {"hammer": (3, 1), "axe": (2, 0), "mallet": (0, 1), "electric_shaver": (3, 1), "microphone": (2, 0),
        "flashlight": (0, 2), "mug": (3, 1)}


@pytest.fixture(autouse=True)
def one_torch_thread():
    """One torch thread: on a busy 2-core CI machine a second one mostly waits."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


@contextmanager
def no_bar(_label: str):
    yield lambda done, total, desc: None


def build_tiny_store(folder: Path, make_store) -> tuple:
    engine = make_store(folder)
    with db.session_scope(engine) as s:
        for cat, (n_train, n_test) in TINY.items():
            for i in range(n_train + n_test):
                split = "train" if i < n_train else "test"
                insert_object(s, make(Task(f"{cat}/{i:04d}", cat, split, object_seed(0, cat, i)), folder))
        update_fingerprint(s, {"seed": 0, "scale": 0.0, "generator_version": 0})
    return engine, folder


@pytest.fixture(scope="session")
def tiny(tmp_path_factory, make_store):
    """``(engine, home)`` of the tiny store."""
    return build_tiny_store(tmp_path_factory.mktemp("tiny_store"), make_store)


@pytest.fixture
def own_tiny(tmp_path, make_store):
    """A tiny store of the test's own (the session's ``tiny`` takes other tests' imports); ``tiny_weights``
    serve it, its objects being the same."""
    return build_tiny_store(tmp_path / "own_tiny", make_store)


@pytest.fixture(scope="session")
def tiny_weights(tiny):
    """Checkpoints quick-trained on the tiny store (served set)."""
    from ccfg.models.transfer.train.pipeline import TrainOptions, train_all

    engine, home = tiny
    out = home / "weights"
    summary = train_all(engine, home, TrainOptions(out_dir=out, variants_dir=home / "variants", quick=True), no_bar)
    return out, summary
