"""The public synthesize() API: valid outputs, the caller-frame round trip (rotated, moved, mm),
point-set input, the support plane, rotation-prior selection and input errors."""

from __future__ import annotations

import numpy as np
import pytest
import torch
import trimesh
from scipy.spatial.transform import Rotation

from ccfg.kg.catalog.shapes import generate
from ccfg.kg.mesh.frame import ObjectFrame
from ccfg.kg.mesh.labelled import LabelledMesh
from ccfg.kg.mesh.sampling import sample_surface
from ccfg.kg.ontology import default_ontology
from ccfg.models.rotation_prior.model import RotationPrior
from ccfg.synthesis.grasp import Grasp
from ccfg.synthesis.options import GraspOptions, OptionsError
from ccfg.synthesis.synthesize import (
    GraspTarget,
    PointSet,
    SynthesisError,
    SynthesisRequest,
    Tuning,
    default_hand,
    synthesize,
)

STEPS = (50, 100)
CATEGORY, GRASP_TYPE = "hammer", "hammer"


def _pregrasp(hand):
    try:
        from ccfg.synthesis.pregrasp import pregrasp_q
    except ImportError:  # until the pre-grasp module lands: a slightly flexed open hand
        q = torch.zeros(1, hand.n_joints)
        for f in ("FF", "MF", "RF", "LF"):
            q[0, hand.joint_names.index(f"robot0:{f}J2")] = 0.5
            q[0, hand.joint_names.index(f"robot0:{f}J1")] = 0.6
        for name, v in {"THJ4": 0.6, "THJ3": 1.0, "THJ1": 0.2}.items():
            q[0, hand.joint_names.index(f"robot0:{name}")] = v
        return hand.tie_coupled(q)[0]
    return pregrasp_q(hand, GRASP_TYPE)


@pytest.fixture(scope="module")
def hand():
    return default_hand()


@pytest.fixture(scope="module")
def hammer():
    lm = generate(CATEGORY, 0).mesh
    cat = default_ontology().categories[CATEGORY]
    return lm, [cat.part(n).touch_code for n in lm.part_names]


def _target(obj, codes=None, grasp_type=GRASP_TYPE, **kw) -> GraspTarget:
    return GraspTarget(obj=obj, touch_codes=codes, grasp_type=grasp_type, **kw)


def _run(hand, obj, codes=None, frame="pca", units="m", **options):
    """The test's hammer pre-grasp, 3 candidates, the heuristic (unless ``options`` say otherwise)."""
    options = {"k": 3, "steps": STEPS, "rotation_prior": "none", **options}
    return synthesize(_target(obj, codes, frame=frame, units=units), GraspOptions(**options),
                      Tuning(pregrasp=_pregrasp(hand)))


@pytest.fixture(scope="module")
def canonical(hand, hammer):
    lm, codes = hammer
    return _run(hand, lm, codes, frame="canonical")


def _moved(lm: LabelledMesh):
    """A rotated, translated copy in millimetres, and the pose P (m) with x_caller = P x_canonical."""
    rot = Rotation.from_euler("xyz", [35, -60, 110], degrees=True).as_matrix()
    shift = np.array([0.25, -0.4, 0.1])
    verts = (lm.mesh.vertices @ rot.T + shift) * 1000.0
    moved = LabelledMesh(trimesh.Trimesh(verts, lm.mesh.faces, process=False), lm.face_part, list(lm.part_names))
    pose = np.eye(4)
    pose[:3, :3], pose[:3, 3] = rot, shift
    return moved, pose


def _link_distances(hand, grasp: Grasp, points_m: np.ndarray, codes: np.ndarray) -> dict[int, float]:
    """Distance of each required link of ``grasp`` (posed in the caller frame) to the caller's samples
    carrying its bit."""
    m = torch.tensor(grasp.palm_matrix(), dtype=torch.float32)
    q = torch.tensor([grasp.joint_positions], dtype=torch.float32)
    with torch.no_grad():
        surf = hand.surface_points(q, m[None, :3, 3], m[None, :3, :3])[0].numpy()
    out = {}
    for link in range(16):
        sel = (codes >> link) & 1 == 1
        if sel.any():
            d = np.linalg.norm(surf[link][:, None] - points_m[sel][None], axis=-1)
            out[link] = float(d.min())
    return out


def test_outputs_are_valid(hand, canonical):
    grasps = canonical
    assert len(grasps) == 3 and [g.rank for g in grasps] == [0, 1, 2]
    keys = [(not g.success, not (g.criterion and g.criterion.met), not (g.holding and g.holding.holds),
             g.energy["total"]) for g in grasps]
    assert keys == sorted(keys)  # successes first, then the type's criterion, holding, then by energy
    best = grasps[0]
    assert best.success and best.reason is None
    assert best.touch_satisfaction >= 0.9 and best.penetration_m <= 0.005
    for g in grasps:
        assert g.joint_names == list(hand.joint_names) and len(g.joint_names) == 22
        assert g.joint_names[0] == "robot0:FFJ3" and g.real_joint_names[0] == "FFJ4"
        assert len(g.actuator_names) == len(g.actuator_targets) == 20
        assert len(g.real_actuator_names) == len(g.real_actuator_targets) == 20
        q = torch.tensor([g.joint_positions], dtype=torch.float32)
        assert (q >= hand.lower).all() and (q <= hand.upper).all()
        assert hand.coupling_violation(q).max() <= 1e-5
        for pose in (g.palm_pose, g.palm_pose_normalised, g.approach_pose):
            quat, m = np.asarray(pose.quaternion_wxyz), np.asarray(pose.matrix)
            assert abs(np.linalg.norm(quat) - 1) < 1e-9
            x, y, z, w = Rotation.from_matrix(m[:3, :3]).as_quat()
            assert abs(abs(quat @ [w, x, y, z]) - 1) < 1e-9  # matrix rotation == quaternion
            np.testing.assert_allclose(m[:3, 3], pose.position)
            np.testing.assert_allclose(m[3], [0, 0, 0, 1])
            np.testing.assert_allclose(m[:3, :3] @ m[:3, :3].T, np.eye(3), atol=1e-9)
        assert g.palm_pose.link == "robot0:palm" and g.palm_pose.units == "m"
        # the approach pose: 6 cm back along the palm normal (-y), with the pre-grasp joints
        palm = g.palm_matrix()
        np.testing.assert_allclose(g.approach_matrix()[:3, 3] - palm[:3, 3], 0.06 * palm[:3, 1], atol=1e-6)
        assert len(g.approach_pose.joint_positions) == 22
        assert [d.hand_part for d in g.link_distances][:3] == ["thumb.distal", "thumb.middle", "thumb.proximal"]
        assert all(d.distance_m is not None for d in g.link_distances if d.required)
        assert set(g.energy) >= {"attraction", "repulsion", "penetration", "self_collision", "total"}
        assert 0 <= g.rotation_candidate.index < 24 and g.rotation_candidate.source == "heuristic (rotation_prior=none)"
        assert g.timings["total"] > 0
        assert Grasp.from_json(g.to_json()) == g


def test_caller_frame_round_trip_rotated_moved_mm(hand, hammer, canonical):
    lm, codes = hammer
    moved, pose = _moved(lm)
    # with the exact frame the optimiser sees the same object: the pose maps back onto the canonical one
    frame = ObjectFrame(1e-3, pose[:3, :3].T, pose[:3, 3])
    again = _run(hand, moved, codes, frame=frame)
    ref, got = canonical[0], again[0]
    np.testing.assert_allclose(got.palm_matrix(), pose @ ref.palm_matrix(), atol=3e-3)
    np.testing.assert_allclose(got.palm_matrix(normalised=True), ref.palm_matrix(normalised=True), atol=3e-3)
    np.testing.assert_allclose(got.joint_positions, ref.joint_positions, atol=0.03)
    # with its own PCA frame (frame="pca") the grasp differs, but posed in the caller's frame its
    # required links touch their parts there
    pca = _run(hand, moved, codes, units="mm")[0]
    assert pca.success
    samples = sample_surface(moved, codes, 4096, seed=1)
    dist = _link_distances(hand, pca, samples["xyz"] * 1e-3, samples["touch_code"].astype(np.int64))
    assert max(dist.values()) <= 0.011
    reported = {d.bit: d.distance_m for d in pca.link_distances if d.required}
    assert reported.keys() == dist.keys()


def test_point_set_input_and_support_plane(hand, hammer):
    lm, codes = hammer
    s = sample_surface(lm, codes, 2048, seed=0)
    rot = np.diag([1.0, -1.0, -1.0])  # caller frame: the hammer stands on its head (+z canonical)
    points, normals = s["xyz"] @ rot.T, s["normal"] @ rot.T
    floor = float(points[:, 2].min())  # the table under the head
    grasps = _run(hand, PointSet(points, normals, s["touch_code"]), frame="canonical", support_plane_z=floor)
    assert len(grasps) == 3
    for g in grasps:
        m = torch.tensor(g.palm_matrix(), dtype=torch.float32)
        q = torch.tensor([g.joint_positions], dtype=torch.float32)
        with torch.no_grad():
            spheres = hand.sphere_points(q, m[None, :3, 3], m[None, :3, :3])[0]
        lowest = (spheres[:, 2] - hand.sphere_radii).min().item()
        assert lowest >= floor - 0.004, g.rank
    assert grasps[0].success


def test_rotation_prior_choice(hand, hammer):
    lm, codes = hammer
    prior = RotationPrior()
    order, _ = prior.rank(sample_surface(lm, codes, 512, 0)["xyz"], sample_surface(lm, codes, 512, 0)["touch_code"],
                          GRASP_TYPE)
    grasps = _run(hand, lm, codes, frame="canonical", rotation_prior=prior, k=2, steps=(5, 5))
    sources = {g.rotation_candidate.source for g in grasps}
    assert sources == {"rotation_prior (R0) + heuristic (rotation_prior=given model)"}
    default = _run(hand, lm, codes, frame="canonical", rotation_prior="default", k=1, steps=(5, 5))[0]
    assert default.rotation_candidate.source.startswith(("rotation_prior", "heuristic"))
    batch = _run(hand, lm, codes, frame="canonical", rotation_prior="default", k=2, steps=(5, 5))
    assert all(g.rotation_candidate.source == "heuristic (rotation_prior=default with k > 1)" for g in batch)
    forced = _run(hand, lm, codes, frame="canonical", rotation_prior="prior", k=2, steps=(5, 5))  # an explicit choice
    assert all(g.rotation_candidate.source.startswith(("rotation_prior (R0)", "heuristic (rotation_prior=prior; no"))
               for g in forced)
    given = _run(hand, lm, codes, frame="canonical", candidates=(5, 7), k=2, steps=(5, 5))
    assert sorted(g.rotation_candidate.index for g in given) == [5, 7]
    assert all(g.rotation_candidate.source == "given" for g in given)
    assert order  # the prior ranks all 24


def test_input_errors(hand, hammer):
    lm, codes = hammer
    with pytest.raises(SynthesisError, match="grasp_type"):
        synthesize(_target(lm, codes, grasp_type=""))
    with pytest.raises(SynthesisError, match="touch_codes"):
        synthesize(_target(lm))
    with pytest.raises(SynthesisError, match="frame"):
        synthesize(_target(lm, codes, frame="sideways"))
    with pytest.raises(ValueError, match="touch codes for"):
        synthesize(_target(lm, codes[:1], frame="canonical"))
    with pytest.raises(ValueError, match="across"):  # metres given as millimetres
        synthesize(_target(lm, codes, units="mm"))
    # codes that touch nothing are grasped by the fallback (tests/synthesis/test_fallback.py), not refused
    with pytest.raises(SynthesisError, match="penetration=mesh needs a mesh"):  # points only
        pts = sample_surface(lm, codes, 256, seed=0)
        synthesize(_target(PointSet(pts["xyz"], pts["normal"], pts["touch_code"])), GraspOptions(penetration="mesh"))
    # options are checked when they are made, before any work
    with pytest.raises(OptionsError, match="success must be"):
        GraspOptions(success="touching")  # type: ignore[arg-type]
    with pytest.raises(OptionsError, match="mass_kg"):
        GraspOptions(mass_kg=0.0)
    with pytest.raises(OptionsError, match="k must be"):
        GraspOptions(k=0)
    with pytest.raises(OptionsError, match="candidates"):
        GraspOptions(candidates=(24,))
    with pytest.raises(OptionsError, match="rotation_prior"):
        GraspOptions(rotation_prior="always")  # type: ignore[arg-type]
    with pytest.raises(TypeError):  # keyword-only
        GraspOptions(3)  # type: ignore[misc]


def test_success_means_holding(hand, canonical, hammer):
    """The default flag: contact, penetration, the grasp type's criterion and the holding measure, each
    recorded; the hammer's handle ends across the palm. ``success="contact"`` is the flag as it was."""
    for g in canonical:
        if g.success:
            assert g.criterion is not None and g.criterion.met and g.holding is not None and g.holding.holds
            assert all(d.touching for d in g.link_distances if d.required) and g.penetration_m <= 0.005
            assert g.criterion.measures["across_palm_deg"] >= 60 and g.criterion.measures["enclosure_deg"] >= 180
        elif g.criterion is not None:  # assessed (contact and penetration held) and failed the rest
            assert not (g.criterion.met and g.holding.holds) and ("criterion" in g.reason or "holding" in g.reason)
    from ccfg.synthesis.grasp_types import typical_mass

    assert canonical[0].holding.mass_kg == pytest.approx(typical_mass("hammer"))  # no mass given
    assert 0.05 < typical_mass("hammer") < 0.5 and typical_mass("pen") < typical_mass("drill")
    lm, codes = hammer
    old = _run(hand, lm, codes, frame="canonical", success="contact", k=1)
    assert old[0].criterion is None and old[0].holding is None
    heavy = [g for g in _run(hand, lm, codes, frame="canonical", k=4, mass_kg=40.0) if g.holding is not None]
    assert heavy and not any(g.holding.holds or g.success for g in heavy)  # assessed and none holds 40 kg
    assert all("holding: resists" in g.reason for g in heavy if g.criterion.met)


def test_wrap_candidates_put_the_handle_across_the_palm(hand, hammer):
    """With ``success="holding"`` a hammer's candidate rotations whose finger direction runs along the
    handle go last; the criterion then tells an along-the-handle grasp from a wrapped one on real hand
    poses (the along one made with the old synthesiser, which keeps its rotation)."""
    from ccfg.models.rotation_prior.model import candidate_rotations
    from ccfg.synthesis.grasp_types import across_palm_deg, assess, grip_axis
    from ccfg.synthesis.synthesize import across_first, object_model, prepare

    lm, codes = hammer
    model = object_model(lm, codes, frame="canonical")
    axis = grip_axis("hammer", model.points.numpy().astype(np.float64), model.bits.numpy())
    angle = {k: across_palm_deg(axis, np.asarray(r, dtype=np.float64)) for k, r in enumerate(candidate_rotations())}
    new = prepare(SynthesisRequest(_target(model, grasp_type="hammer"), GraspOptions(k=24, success="holding")))
    np.testing.assert_allclose(new.grip_axis, axis)  # computed once, kept for the across-the-palm term
    assert all(angle[k] >= 60 for k in new.candidates[:16]) and all(angle[k] < 60 for k in new.candidates[16:])
    order = across_first(list(range(24)), axis)  # whatever the heuristic's order was
    assert [angle[k] >= 60 for k in order] == [True] * 16 + [False] * 8 and sorted(order) == list(range(24))
    pen = prepare(SynthesisRequest(_target(model, grasp_type="pen"), GraspOptions(k=2)))
    assert pen.grip_axis is None and across_first(list(range(24)), None) == list(range(24))  # not a wrap type
    along = min(angle, key=angle.get)
    across = new.candidates[0]
    (g_along,) = synthesize(_target(model, grasp_type="hammer"),
                            GraspOptions(candidates=(along,), steps=STEPS, success="contact"))
    # the optimiser's own steps: with the wrench term the shortened run leaves the palm at the 1 cm edge
    (g_across,) = synthesize(_target(model, grasp_type="hammer"), GraspOptions(candidates=(across,)))

    def judged(g):
        m = np.asarray(g.palm_pose_normalised.matrix)
        pts, nrm = hand.surface_points(torch.tensor([g.joint_positions]), torch.tensor(m[None, :3, 3]).float(),
                                       torch.tensor(m[None, :3, :3]).float(), with_normals=True)
        return assess(pts[0].double().numpy(), nrm[0].double().numpy(), m[:3, :3], model, "hammer", 0.5).criterion

    c_along, c_across = judged(g_along), judged(g_across)
    assert not c_along.met and c_along.measures["across_palm_deg"] < 30
    assert c_across.met and c_across.measures["across_palm_deg"] >= 60, c_across.reason
    assert g_across.criterion is not None and g_across.criterion.met == c_across.met


def test_object_model_builders(hand, hammer):
    from ccfg.synthesis.object_model import ObjectModel

    lm, codes = hammer
    from_mesh = ObjectModel.from_mesh(lm, codes, n_points=1024, seed=0)
    cache = sample_surface(lm, codes, 1024, seed=0)
    from_cache = ObjectModel.from_samples(cache, lm.part_names, codes)
    torch.testing.assert_close(from_cache.points, from_mesh.points)
    assert from_cache.part_names == from_mesh.part_names == tuple(lm.part_names)
    assert from_cache.part_codes == tuple(codes)
    head, handle = from_cache.part_centroids
    assert head[2] > 0.09 and handle[2] < head[2]  # the head is at the top of the canonical hammer
    assert from_cache.required.sum() == bin(codes[1]).count("1")
    # a point set without parts gets one pseudo-part per distinct code
    from_pts = ObjectModel.from_points(cache["xyz"], cache["normal"], cache["touch_code"], n_points=512)
    assert from_pts.n_points == 512 and len(from_pts.part_names) == 2
    grasps = synthesize(_target(from_cache), GraspOptions(k=1, steps=(5, 5)), Tuning(pregrasp=_pregrasp(hand)))
    assert len(grasps) == 1 and grasps[0].link_distances[3].parts == ["handle"]


def test_prior_picks_r0_then_the_heuristic_ranks():
    from ccfg.synthesis.synthesize import prior_first
    assert prior_first([3, 1, 2], [0, 3, 1, 2]) == [3, 0, 1, 2]
    assert prior_first([5, 4], [4, 5, 6]) == [5, 4, 6]
