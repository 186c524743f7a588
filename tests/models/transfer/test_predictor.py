"""The predictor on the tiny store: well-formed answers in the caller's frame, explanations naming real
neighbours, objects imported later joining the graph, relabelled neighbours changing the prediction."""

import json

import numpy as np
import pytest
import sqlalchemy as sa

from ccfg.kg import store
from ccfg.kg import touch_code as tc
from ccfg.kg.catalog.build import samples_path
from ccfg.kg.catalog.io import export_dir, import_dir
from ccfg.kg.graph.relations import KINDS
from ccfg.kg.mesh.sampling import load_samples
from ccfg.kg.ontology import default_ontology
from ccfg.kg.store import db
from ccfg.models.transfer.classifiers import group_names
from ccfg.models.transfer.predictor import PredictOptions, PredictorError, TouchCodePredictor, prepare_cloud
from ccfg.models.transfer.result import TouchCodeResult


@pytest.fixture(scope="module")
def predictor(tiny, tiny_weights):
    engine, home = tiny
    return TouchCodePredictor(engine, home, tiny_weights[0])


def _rotation(seed):
    q, r = np.linalg.qr(np.random.default_rng(seed).normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    return q if np.linalg.det(q) > 0 else -q


def _sample(home, key):
    return load_samples(samples_path(home, key))


def test_result_is_well_formed_and_in_the_callers_frame(tiny, predictor):
    _, home = tiny
    s = _sample(home, "flashlight/0000")
    rot = _rotation(0)
    pts = (s["xyz"] @ rot.T + [0.1, 0.2, 0.3]) * 1000.0  # another frame, millimetres, shuffled order
    order = np.random.default_rng(1).permutation(len(pts))
    r = predictor.predict(points=pts[order], normals=(s["normal"] @ rot.T)[order], units="mm")
    assert r.n_points == len(pts) == len(r.codes) == len(r.part_ids)
    assert np.allclose(np.asarray(r.points_m), pts[order] / 1000.0, atol=1e-6)
    assert set(r.codes) <= set(predictor.codebook.codes.tolist())
    assert sum(p.points for p in r.parts) == r.n_points
    for p in r.parts:
        ids = np.asarray(r.part_ids) == p.id
        assert (np.asarray(r.codes)[ids] == p.code).all() and p.code_text == tc.to_text(p.code)
    for k in KINDS:
        g = r.groups[k]
        assert g.source == "pointnet2" and g.group in group_names(k)
        assert sum(g.probabilities.values()) == pytest.approx(1, abs=1e-4)
    assert r.grasp_type == r.groups["grasp_type"].group
    frame = r.object_frame()
    assert np.allclose(frame.to_normalised(pts[order]), np.asarray(r.points_normalised_m), atol=1e-6)
    points, normals, codes, fr = r.synthesis_inputs()
    assert np.allclose(points, pts[order]) and fr.scale == 1e-3 and len(codes) == len(normals)
    assert set(r.timings) >= {"normalise", "encode", "classify", "attach", "gat", "decode", "total"}
    back = TouchCodeResult.model_validate_json(r.to_json())
    assert back == r and "codes" not in json.loads(r.to_json(points=False))


def test_same_object_in_any_frame_gets_the_same_codes(tiny, predictor):
    _, home = tiny
    s = _sample(home, "mug/0003")
    a = predictor.predict(points=s["xyz"], normals=s["normal"], options=PredictOptions(ordered=True, groups=None))
    rot = _rotation(2)
    b = predictor.predict(points=s["xyz"] @ rot.T, normals=s["normal"] @ rot.T, options=PredictOptions(ordered=True))
    assert np.mean(np.asarray(a.codes) == np.asarray(b.codes)) > 0.9


def test_explanation_names_real_known_neighbours(tiny, predictor):
    engine, home = tiny
    s = _sample(home, "mallet/0000")
    r = predictor.predict(points=s["xyz"], normals=s["normal"], options=PredictOptions(ordered=True, category="mallet"))
    assert r.explanation and all(g.source == "given" for g in r.groups.values())
    with db.session_scope(engine) as sess:
        known = dict(sess.execute(sa.select(store.Object.key, store.Object.split)).all())
    onto = default_ontology()
    mallet = onto.categories["mallet"]
    for c in r.explanation:
        assert known[c.key] == "train"
        cat = onto.categories[c.category]
        groups = [k for k in c.relation_kinds if k != "embedding"]
        assert groups == [k for k in KINDS if cat.group(k) == mallet.group(k)]
        assert groups or "embedding" in c.relation_kinds  # joined by a shared group or as one of the nearest by z
        assert (c.similarity is not None) == ("embedding" in c.relation_kinds)
    # hammer and axe share all three kinds with mallet, the microphone its shape only
    assert {c.category for c in r.explanation if c.relation_kinds[:3] == list(KINDS)} <= {"hammer", "axe"}
    assert [c.attention for c in r.explanation] == sorted((c.attention for c in r.explanation), reverse=True)


def test_the_embedding_relation_joins_the_nearest_known_objects_by_z_and_imports_at_once(own_tiny, tiny_weights,
                                                                                       tmp_path):
    """The computed relation: a query receives from the known objects nearest to its ``z`` (cosine) whatever its
    groups, an object imported after training among them at once; never an admin link kind, never the query."""
    import torch

    engine, home = own_tiny
    predictor = TouchCodePredictor(engine, home, tiny_weights[0])
    k = predictor.gat.config.embedding
    assert k > 0 and predictor.gat_ck.path.name == "touch_gat_embedding.pt"
    s = _sample(home, "flashlight/0000")
    wrong = {"shape": "compact_box", "layout": "top_buttons_low_body", "grasp_type": "mouse"}  # a mouse's groups
    opts = PredictOptions(ordered=True, groups=wrong)
    r = predictor.predict(points=s["xyz"], normals=s["normal"], options=opts)
    z, _ = predictor.encode(prepare_cloud(s["xyz"], s["normal"], ordered=True))
    with db.session_scope(engine) as sess:
        near = predictor.embedding_neighbours(sess, z)
        lib = predictor.known_library(sess)
        nbs = predictor.neighbours(sess, 0, wrong, z=z)
    zl = torch.nn.functional.normalize(torch.as_tensor(lib.z), dim=-1)
    best = torch.argsort(-(zl @ torch.nn.functional.normalize(z, dim=-1)))[:k].tolist()
    assert [oid for oid, _ in near] == [int(lib.object_ids[i]) for i in best]
    joined = {nb.node.object_id for nb in nbs if "embedding" in nb.kinds}
    assert joined == {oid for oid, _ in near} and all(0 < nb.similarity <= 1 for nb in nbs if "embedding" in nb.kinds)
    assert any(c.relation_kinds == ["embedding"] for c in r.explanation)
    # a labelled copy of this very flashlight arrives (sampled anew): the nearest by z though no group joins it
    export_dir(engine, home, tmp_path / "export", keys=["flashlight/0000"])
    (key,) = import_dir(engine, home, tmp_path / "export", split="train", source="import")
    after = predictor.predict(points=s["xyz"], normals=s["normal"], options=opts)
    mine = [c for c in after.explanation if c.key == key]
    assert mine and mine[0].relation_kinds == ["embedding"] and mine[0].similarity > 0.99
    assert not mine[0].in_training_graph
    with db.session_scope(engine) as sess:
        assert predictor.embedding_neighbours(sess, z)[0][1] == pytest.approx(mine[0].similarity, abs=1e-6)


def test_bad_input_is_a_user_error(predictor):
    with pytest.raises(PredictorError, match="at least"):
        predictor.predict(points=np.zeros((10, 3)))
    with pytest.raises(PredictorError, match="shape"):
        predictor.predict(points=np.zeros((500, 2)))
    with pytest.raises(PredictorError, match="unknown category"):
        predictor.predict(points=np.random.default_rng(0).normal(size=(500, 3)) * 0.05,
                          options=PredictOptions(category="spaceship"))


def test_an_imported_object_joins_the_graph_and_relabelling_changes_the_prediction(tiny, tiny_weights, tmp_path):
    engine, home = tiny
    predictor = TouchCodePredictor(engine, home, tiny_weights[0])
    s = _sample(home, "flashlight/0001")
    query = {"points": s["xyz"], "normals": s["normal"], "options": PredictOptions(ordered=True, category="flashlight")}
    before = predictor.predict(**query)
    assert not any(c.category == "flashlight" for c in before.explanation)
    # a labelled flashlight arrives (as `ccfg catalog import` stores it): known at once, no retraining
    export_dir(engine, home, tmp_path / "export", keys=["flashlight/0000"])
    (key,) = import_dir(engine, home, tmp_path / "export", split="train", source="import")
    after = predictor.predict(**query)
    assert after.graph["kg_version"] > before.graph["kg_version"]
    mine = [c for c in after.explanation if c.key == key]
    assert mine and not mine[0].in_training_graph and mine[0].relation_kinds[:3] == list(KINDS)
    with db.session_scope(engine) as sess:
        oid = sess.scalar(sa.select(store.Object.id).where(store.Object.key == key))
        assert sess.scalar(sa.select(sa.func.count()).select_from(store.ObjectEmbedding)
                           .where(store.ObjectEmbedding.object_id == oid)) == 1
    # relabel the imported neighbour: every part gets the palm-only code
    z_before = predictor.embeddings[oid][1].clone()
    with db.session_scope(engine) as sess:
        for part in sess.scalars(sa.select(store.ObjectPart).where(store.ObjectPart.object_id == oid)):
            part.touch_code = tc.from_parts(["palm"])
        store.bump_version(sess, f"relabel {key}")
    relabelled = predictor.predict(**query)
    assert not np.allclose(predictor.embeddings[oid][1].numpy(), z_before.numpy())
    assert relabelled.codes != after.codes or relabelled.explanation != after.explanation
    assert tc.from_parts(["palm"]) in predictor.codebook.codes.tolist()


def test_an_unlabelled_mesh_becomes_a_grasp_input(tiny, predictor, tmp_path):
    """``ccfg grasp MESH`` without ``--category``: an OBJ in millimetres and another frame, its touch codes
    predicted, its faces grouped by predicted code into parts, then a grasp of the predicted type."""
    from ccfg.kg.mesh.labelled import read_ply
    from ccfg.synthesis.inputs import GraspInputError, from_unlabelled_mesh

    _, home = tiny
    mesh = read_ply(home / "catalog" / "meshes" / "hammer" / "0003.ply").mesh.copy()
    mesh.vertices = (np.asarray(mesh.vertices) @ _rotation(3).T + 0.2) * 1000.0
    path = tmp_path / "hammer_mm.obj"
    mesh.export(path)
    gi, result = from_unlabelled_mesh(path, "mm", predictor)
    assert gi.category is None and gi.units == "mm" and gi.frame == "pca"
    assert gi.grasp_type == result.grasp_type in default_ontology().grasp_types
    assert len(gi.mesh.part_names) == len(gi.touch_codes) == len(set(gi.touch_codes))
    assert set(gi.touch_codes) <= {int(c) for c in result.codes}
    assert len(gi.mesh.face_part) == len(mesh.faces)
    assert set(gi.mesh.face_part.tolist()) == set(range(len(gi.touch_codes)))
    from ccfg.synthesis.options import GraspOptions
    from ccfg.synthesis.synthesize import synthesize

    grasps = synthesize(gi.target(), GraspOptions(k=1, steps=(2, 3)))
    assert len(grasps) == 1 and len(grasps[0].joint_names) == 22
    with pytest.raises(GraspInputError, match="cannot read mesh"):
        (tmp_path / "bad.obj").write_text("v 1 2\nf 1 2 3\n")
        from_unlabelled_mesh(tmp_path / "bad.obj", "m", predictor)


def test_a_given_frame_candidate_is_the_frame_the_models_see(tiny, predictor):
    """``PredictOptions.frame``: candidate 0 is the PCA frame (the same answer as none given); another
    candidate shows the models the object turned (the normalised points are the PCA ones permuted and
    flipped), and the codes come back on the caller's points either way."""
    from ccfg.models.transfer.geometry.normalise import frame_candidates, signed_permutations

    _, home = tiny
    s = _sample(home, "mug/0003")
    pts, nrm = s["xyz"].astype(np.float64), s["normal"].astype(np.float64)
    cands = frame_candidates(pts)
    plain = predictor.predict(points=pts, normals=nrm, options=PredictOptions(ordered=True))
    same = predictor.predict(points=pts, normals=nrm, options=PredictOptions(ordered=True, frame=cands[0]))
    assert same.codes == plain.codes
    turned = predictor.predict(points=pts, normals=nrm, options=PredictOptions(ordered=True, frame=cands[9]))
    s9 = signed_permutations()[9]
    assert np.allclose(np.asarray(turned.points_normalised_m), np.asarray(plain.points_normalised_m) @ s9.T,
                       atol=1e-6)
    assert np.allclose(np.asarray(turned.points_m), pts, atol=1e-6) and len(turned.codes) == len(pts)


def test_every_method_answers_and_retrieval_names_the_known_objects_it_aligned(tiny, predictor):
    """``PredictOptions.method``: the GAT alone, retrieval and alignment, and both fused. Retrieval lists the
    known (train-split) objects whose codes voted, best fit first, weights summing to 1; a bad name is refused."""
    engine, home = tiny
    s = _sample(home, "hammer/0003")
    answers = {m: predictor.predict(points=s["xyz"], normals=s["normal"],
                                    options=PredictOptions(ordered=True, method=m))
               for m in ("gat", "retrieval", "fused")}
    assert {m: a.method for m, a in answers.items()} == {m: m for m in answers}
    gat = answers["gat"]  # the GAT lists no retrieval unless its decoding touched nothing (the fallback's votes)
    assert (gat.retrieved == []) == (gat.fallback is None) and "retrieval" in gat.timings
    got = answers["retrieval"].retrieved
    assert got and sum(o.weight for o in got) == pytest.approx(1.0)
    assert [o.fit_distance for o in got] == sorted(o.fit_distance for o in got)
    with db.session_scope(engine) as sess:
        split = dict(sess.execute(sa.select(store.Object.key, store.Object.split)).all())
    assert all(split[o.key] == "train" for o in got)
    # a stored hammer predicted as itself is never its own neighbour
    with db.session_scope(engine) as sess:
        oid = sess.scalar(sa.select(store.Object.id).where(store.Object.key == got[0].key))
    s0 = _sample(home, got[0].key)
    again = predictor.predict(points=s0["xyz"], normals=s0["normal"],
                              options=PredictOptions(ordered=True, method="retrieval", object_id=oid))
    assert got[0].key not in {o.key for o in again.retrieved}
    with pytest.raises(PredictorError, match="method must be one of"):
        predictor.predict(points=s["xyz"], options=PredictOptions(method="oracle"))


def test_decoding_that_touches_nothing_falls_back_to_aligned_neighbours(tiny, tiny_weights, monkeypatch):
    """Never empty: when decoding gives code 0 everywhere for an object of graspable size, the GAT's most
    attended neighbours aligned to it vote, and the answer says so; an object far too large stays untouched."""
    import torch

    engine, home = tiny
    predictor = TouchCodePredictor(engine, home, tiny_weights[0], method="gat")
    zero = int(np.searchsorted(predictor.codebook.codes, 0))
    bits = predictor.codebook.bits

    def nothing(feats, z_primes):  # every bit strongly off: code 0 wins everywhere
        return torch.full((feats.shape[0], bits.shape[1]), -20.0)

    monkeypatch.setattr(predictor, "decode", nothing)
    s = _sample(home, "hammer/0003")
    r = predictor.predict(points=s["xyz"], normals=s["normal"], options=PredictOptions(ordered=True))
    assert np.count_nonzero(r.codes) >= 48 and r.fallback is not None  # a patch a hand can take
    assert r.fallback.level == "touch_codes" and r.fallback.method == "aligned_neighbours"
    assert "attended" in r.fallback.detail and r.retrieved
    assert predictor.codebook.codes[zero] == 0
    tiny_one = predictor.predict(points=s["xyz"] * 0.05, normals=s["normal"], options=PredictOptions(ordered=True))
    extent = float(np.ptp(s["xyz"] * 0.05, axis=0).max())
    assert (tiny_one.fallback is None) == (not TouchCodePredictor.graspable(extent, tiny_one.grasp_type))
    assert (tiny_one.fallback is None) == (not any(tiny_one.codes))


def test_graspable_size_is_the_grasp_types_size_range_widened_by_half():
    hammer = [c.size_m for c in default_ontology().categories.values() if c.grasp_type == "hammer"]
    lo, hi = min(a for a, _ in hammer), max(b for _, b in hammer)
    assert TouchCodePredictor.graspable(lo, "hammer") and TouchCodePredictor.graspable(hi * 1.4, "hammer")
    assert not TouchCodePredictor.graspable(lo / 1.6, "hammer") and not TouchCodePredictor.graspable(hi * 1.6, "hammer")


def test_an_imported_object_joins_the_retrieval_library_at_once(tiny, tiny_weights, tmp_path):
    """Imported labelled objects are known at once; with every known object in scope (not only those of the
    query's likely grasp types, which the tiny store's quick classifier gets wrong), the same shape fits best."""
    from ccfg.models.transfer.retrieval import RetrievalConfig

    engine, home = tiny
    predictor = TouchCodePredictor(engine, home, tiny_weights[0], retrieval=RetrievalConfig(scope="all"))
    with db.session_scope(engine) as sess:
        before = set(predictor.known_library(sess).keys)
    export_dir(engine, home, tmp_path / "export", keys=["flashlight/0001"])
    (key,) = import_dir(engine, home, tmp_path / "export", split="train", source="import")
    s = _sample(home, "flashlight/0001")
    r = predictor.predict(points=s["xyz"], normals=s["normal"], options=PredictOptions(ordered=True))
    with db.session_scope(engine) as sess:
        after = set(predictor.known_library(sess).keys)
    assert after - before == {key}
    assert r.retrieved[0].key == key  # the same shape fits best
    # relabelled: the library reads that object again (the others are kept as they were)
    with db.session_scope(engine) as sess:
        oid = sess.scalar(sa.select(store.Object.id).where(store.Object.key == key))
        for part in sess.scalars(sa.select(store.ObjectPart).where(store.ObjectPart.object_id == oid)):
            part.touch_code = tc.from_parts(["palm"])
        store.bump_version(sess, f"relabel {key}")
    relabelled = predictor.predict(points=s["xyz"], normals=s["normal"], options=PredictOptions(ordered=True))
    with db.session_scope(engine) as sess:
        lib = predictor.known_library(sess)
    assert set(lib.codes[lib.keys.index(key)].tolist()) == {tc.from_parts(["palm"])}
    assert relabelled.retrieved[0].key == key and tc.from_parts(["palm"]) in relabelled.codes


def test_the_library_holds_the_newest_added_objects_beside_the_catalog(tiny, tiny_weights, tmp_path, monkeypatch):
    """A store grown past :data:`LIBRARY_ADDED` objects added after training retrieves from the newest ones."""
    from ccfg.models.transfer import predictor as pmod

    engine, home = tiny
    monkeypatch.setattr(pmod, "LIBRARY_ADDED", 1)
    export_dir(engine, home, tmp_path / "export", keys=["mug/0003", "hammer/0003"])
    keys = import_dir(engine, home, tmp_path / "export", split="train", source="import")
    predictor = TouchCodePredictor(engine, home, tiny_weights[0])
    with db.session_scope(engine) as sess:
        lib = predictor.known_library(sess)
        newest = sess.scalar(sa.select(store.Object.key).where(store.Object.source != "catalog",
                                                                store.Object.split == "train")
                             .order_by(store.Object.id.desc()).limit(1))
        catalog = set(sess.scalars(sa.select(store.Object.key).where(store.Object.source == "catalog",
                                                                     store.Object.split == "train")))
    added = set(lib.keys) - catalog
    assert added == {newest} and newest in keys and catalog <= set(lib.keys)


def test_an_unsure_group_also_attaches_through_the_second_likeliest_weighted_by_probability():
    from ccfg.kg.graph.assemble import build_graph
    from ccfg.kg.graph.attach import attach_to_graph
    from ccfg.kg.graph.nodes import GraphNode
    from ccfg.kg.graph.relations import edge_vector
    from ccfg.models.transfer.predictor import _join_second, second_groups

    onto = default_ontology()

    def node(i, cat):
        c = onto.categories[cat]
        return GraphNode(i, f"{cat}/{i:04d}", cat, c.split, {k: c.group(k) for k in KINDS})

    probs = {"shape": {"handle_head": 0.55, "pistol": 0.35, "bottle": 0.10}, "layout": {"two_levers": 0.95,
                                                                                       "side_handle": 0.05}}
    assert second_groups(probs, 0.9) == {"shape": ("pistol", pytest.approx(0.55 / 0.90))}
    assert second_groups(probs, 0.5) == {} and second_groups(probs, None) == {}
    g = build_graph([node(1, "hammer"), node(2, "gun"), node(3, "mug")], KINDS)
    query = {k: onto.categories["hammer"].group(k) for k in KINDS}
    top = 0.55 / 0.90
    nbs = {nb.node.category: nb for nb in _join_second(g, attach_to_graph(g, query), {"shape": ("pistol", top)}, None)}
    assert set(nbs) >= {"hammer", "gun"}
    assert "mug" not in nbs or "shape" not in nbs["mug"].kinds  # neither of the two shape groups
    assert dict(nbs["hammer"].weights)["shape"] == pytest.approx(top)
    gun = nbs["gun"]  # joined through the second-likeliest shape group, weighted by the rest
    assert "shape" in gun.kinds and dict(gun.weights)["shape"] == pytest.approx(1 - top)
    vec = edge_vector(gun.kinds, gun.link, dict(gun.weights))
    assert vec[0] == pytest.approx(1 - top) and all(v in (0.0, 1.0) for v in vec[1:])
