"""camera_ring: every camera sees the target at the image centre, upright, at the asked pose and FOV."""
import numpy as np
import pytest

from avatarpose_core.cameras import CalibrationError
from avatarpose_core.cameras.rig import camera_ring


@pytest.mark.parametrize("distortion", [None, 0.2, [-0.1, 0.02, 0.0, 0.0, 0.0]])
def test_ring_looks_at_the_target(distortion):
    target = np.array([0.5, -0.2, 1.0])
    cams = camera_ring(6, radius=3.0, height=2.0, target=target, width=320, height_px=240, hfov_deg=70,
                       distortion=distortion)
    assert list(cams) == [f"cam{i}" for i in range(6)]
    for i, cam in enumerate(cams.values()):
        np.testing.assert_allclose(cam.project(target[None])[0], [159.5, 119.5], atol=1e-9)
        assert cam.center[2] == pytest.approx(2.0)
        assert np.linalg.norm(cam.center[:2] - target[:2]) == pytest.approx(3.0)
        angle = np.arctan2(*(cam.center[:2] - target[:2])[::-1])
        assert np.cos(angle - 2 * np.pi * i / 6) == pytest.approx(1.0)
        # Z up: a point above the target is higher in the image (smaller v)
        assert cam.project((target + [0, 0, 0.5])[None])[0, 1] < 119.5
        # horizontal FOV: the image edge is 35 degrees off axis (without distortion)
        ideal = cam.replace(dist=np.zeros(5))
        _, d = ideal.rays(np.array([[-0.5, 119.5]]))
        axis = ideal.R[2]
        assert np.degrees(np.arccos(d[0] @ axis)) == pytest.approx(35.0, abs=1e-6)
    assert cams["cam0"].has_distortion == (distortion is not None)


def test_random_distortion_is_seeded_and_per_camera():
    a = camera_ring(3, distortion=0.2, seed=1)
    b = camera_ring(3, distortion=0.2, seed=1)
    c = camera_ring(3, distortion=0.2, seed=2)
    assert all(np.array_equal(a[k].dist, b[k].dist) for k in a)
    assert not np.array_equal(a["cam0"].dist, c["cam0"].dist)
    assert not np.array_equal(a["cam0"].dist, a["cam1"].dist)
    assert all(-0.25 < cam.dist[0] < -0.15 for cam in a.values())


def test_ring_rejects_bad_arguments():
    with pytest.raises(CalibrationError, match="need n >= 1"):
        camera_ring(0)
    with pytest.raises(CalibrationError, match="horizontal FOV"):
        camera_ring(2, hfov_deg=180)
    with pytest.raises(CalibrationError, match="distortion must be"):
        camera_ring(2, distortion=[0.1, 0.2])
