import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from ccfg.kg.mesh.frame import ObjectFrame, ObjectFrameError, pca_frame


def _asymmetric_points(n=3000, seed=0):
    """A 'hammer': a long handle along z plus a head off-centre at +z, +x."""
    rng = np.random.default_rng(seed)
    handle = rng.uniform([-0.01, -0.008, -0.15], [0.01, 0.008, 0.15], (n, 3))
    head = rng.uniform([-0.02, -0.01, 0.12], [0.07, 0.01, 0.15], (n // 3, 3))
    return np.vstack([handle, head])


def test_pca_frame_is_rotation_and_translation_invariant():
    pts = _asymmetric_points()
    ref = pca_frame(pts).to_normalised(pts)
    rot = Rotation.from_euler("xyz", [30, -70, 110], degrees=True).as_matrix()
    moved_mm = (pts @ rot.T + [0.3, -0.2, 0.5]) * 1000.0
    frame = pca_frame(moved_mm, units="mm")
    np.testing.assert_allclose(frame.to_normalised(moved_mm), ref, atol=1e-9)
    norm = frame.to_normalised(moved_mm)
    ext = norm.max(0) - norm.min(0)
    assert ext[2] == ext.max()  # longest axis on z
    np.testing.assert_allclose((norm.max(0) + norm.min(0)) / 2, 0, atol=1e-12)  # bbox centred
    assert np.isclose(np.linalg.det(frame.rotation), 1.0)


def test_round_trip_to_original_frame_in_metres():
    pts = _asymmetric_points() * 1000.0
    frame = pca_frame(pts, units="mm")
    back = frame.to_original(frame.to_normalised(pts))
    np.testing.assert_allclose(back, pts / 1000.0, atol=1e-12)
    pose = np.eye(4)
    pose[:3, :3] = Rotation.from_euler("z", 40, degrees=True).as_matrix()
    pose[:3, 3] = [0.01, 0.02, 0.1]
    orig = frame.pose_to_original(pose)
    # a point fixed in the hand maps the same way either path
    p_hand = np.array([0.0, -0.03, 0.05])
    via_norm = frame.to_original(pose[:3, :3] @ p_hand + pose[:3, 3])
    np.testing.assert_allclose(orig[:3, :3] @ p_hand + orig[:3, 3], via_norm, atol=1e-12)


@pytest.mark.parametrize("scale, units, hint", [(1000.0, "m", "--units mm"), (1e-3, "mm", "--units m"), (5.0, "m", "")])
def test_units_guard(scale, units, hint):
    with pytest.raises(ObjectFrameError, match="a hand grasps objects") as err:
        pca_frame(_asymmetric_points() * scale, units=units)
    assert hint in str(err.value)


def test_bad_input():
    with pytest.raises(ObjectFrameError, match="units must be"):
        pca_frame(_asymmetric_points(), units="inch")
    with pytest.raises(ObjectFrameError, match="non-finite"):
        pca_frame(np.full((10, 3), np.nan))
    assert np.allclose(ObjectFrame.identity().to_normalised([[1, 2, 3]]), [[1, 2, 3]])
