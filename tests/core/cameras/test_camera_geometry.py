"""Camera: validation, projection against OpenCV, undistortion, rays, resizing, world changes."""
import cv2
import numpy as np
import pytest

from avatarpose_core.cameras import CalibrationError, Camera, camera_from_intrinsics, camera_pose_matrix

GOOD = dict(name="c", K=np.diag([500.0, 500.0, 1.0]) + [[0, 0, 100], [0, 0, 80], [0, 0, 0]], dist=np.zeros(5),
            R=np.eye(3), t=np.zeros(3), width=200, height=160)


def test_project_matches_cv2_project_points(distorted_camera, points_in_view):
    cam = distorted_camera
    rvec = cv2.Rodrigues(cam.R)[0]
    expected = cv2.projectPoints(points_in_view, rvec, cam.t, cam.K, cam.dist)[0].reshape(-1, 2)
    np.testing.assert_allclose(cam.project(points_in_view), expected, atol=1e-8)


def test_undistorted_projection_matches_projection_matrix(distorted_camera, points_in_view):
    cam = distorted_camera.replace(dist=np.zeros(5))
    h = np.hstack([points_in_view, np.ones((len(points_in_view), 1))]) @ cam.projection_matrix.T
    np.testing.assert_allclose(cam.project(points_in_view), h[:, :2] / h[:, 2:], atol=1e-9)
    np.testing.assert_allclose(cam.to_camera(cam.center[None]), 0.0, atol=1e-12)


def test_undistort_points_matches_cv2_and_inverts_distortion(distorted_camera, points_in_view):
    cam = distorted_camera
    uv = cam.project(points_in_view)
    expected5 = cv2.undistortPoints(uv.reshape(-1, 1, 2), cam.K, cam.dist, P=cam.K).reshape(-1, 2)
    np.testing.assert_allclose(cam.undistort_points(uv, iterations=5), expected5, atol=1e-8)
    ideal = cam.replace(dist=np.zeros(5)).project(points_in_view)
    assert np.abs(cam.undistort_points(uv) - ideal).max() < 1e-6  # converged, unlike 5 iterations
    assert np.abs(expected5 - ideal).max() > 1e-4


def test_rays_pass_through_the_points(distorted_camera, points_in_view):
    cam = distorted_camera
    origins, dirs = cam.rays(cam.project(points_in_view))
    np.testing.assert_allclose(np.linalg.norm(dirs, axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(origins, np.broadcast_to(cam.center, origins.shape))
    s = np.einsum("ij,ij->i", points_in_view - origins, dirs)
    np.testing.assert_allclose(origins + s[:, None] * dirs, points_in_view, atol=1e-6)
    assert (s > 0).all()


def test_resized_equals_projecting_then_scaling(distorted_camera, points_in_view):
    """Pixel centres at integers: u' = (u + 0.5) * s - 0.5."""
    cam = distorted_camera
    small = cam.resized(160, 96)
    sx, sy = 160 / 640, 96 / 480
    uv = cam.project(points_in_view)
    expected = np.stack([(uv[:, 0] + 0.5) * sx - 0.5, (uv[:, 1] + 0.5) * sy - 0.5], axis=1)
    np.testing.assert_allclose(small.project(points_in_view), expected, atol=1e-9)
    # the image corners map to the image corners
    corners = np.array([[-0.5, -0.5], [639.5, 479.5]])
    back = small.resized(640, 480)
    np.testing.assert_allclose(back.K, cam.K, atol=1e-12)
    assert small.in_image(np.array([[-0.5, -0.5], [159.5, 95.5]])).all()
    assert cam.in_image(corners).all() and not cam.in_image(corners + [[-0.01, 0], [0, 0.01]]).any()


def test_visible_and_in_image(distorted_camera):
    cam = distorted_camera
    front = cam.rays(np.array([[320.0, 240.0]]))[1][0]
    X = np.stack([cam.center + 2.0 * front, cam.center - 2.0 * front])
    assert cam.visible(X).tolist() == [True, False]
    assert cam.in_image(np.array([[10.0, 10.0]]), margin=20).tolist() == [False]


def test_world_transformed_keeps_pixels(distorted_camera, points_in_view):
    T = np.eye(4)
    T[:3, :3] = cv2.Rodrigues(np.array([0.3, 0.1, -0.7]))[0]
    T[:3, 3] = [1.0, -2.0, 0.5]
    moved = distorted_camera.world_transformed(T)
    X_new = points_in_view @ T[:3, :3].T + T[:3, 3]
    np.testing.assert_allclose(moved.project(X_new), distorted_camera.project(points_in_view), atol=1e-8)
    np.testing.assert_allclose(moved.center, T[:3, :3] @ distorted_camera.center + T[:3, 3], atol=1e-12)


def test_pose_matrix_round_trip(distorted_camera):
    cam = distorted_camera
    T = camera_pose_matrix(cam)
    np.testing.assert_allclose(T[:3, 3], cam.center)
    again = camera_from_intrinsics(cam.name, cam.K.ravel(), cam.dist, cam.width, cam.height, T)
    np.testing.assert_allclose(again.R, cam.R, atol=1e-14)
    np.testing.assert_allclose(again.t, cam.t, atol=1e-14)
    np.testing.assert_array_equal(again.K, cam.K)


@pytest.mark.parametrize("change, message", [
    (dict(K=np.eye(2)), "K must have shape"),
    (dict(K=np.diag([-1.0, 1.0, 1.0])), "focal lengths must be positive"),
    (dict(dist=np.zeros(4)), "dist must have shape"),
    (dict(t=[0.0, np.nan, 0.0]), "t has non-finite"),
    (dict(R=np.diag([1.0, 1.0, -1.0])), "R is not a rotation"),
    (dict(R=np.eye(3) * 1.01), "R is not a rotation"),
    (dict(width=0), "width must be a positive integer"),
    (dict(height=10.5), "height must be a positive integer"),
])
def test_invalid_cameras_are_refused_naming_the_camera(change, message):
    with pytest.raises(CalibrationError, match=f"camera 'c'.*{message}"):
        Camera(**{**GOOD, **change})


def test_camera_arrays_are_read_only_and_rotation_is_exact():
    R = cv2.Rodrigues(np.array([0.1, 0.2, 0.3]))[0].round(6)  # as stored in calibration files
    cam = Camera(**{**GOOD, "R": R})
    np.testing.assert_allclose(cam.R @ cam.R.T, np.eye(3), atol=1e-14)
    assert np.abs(cam.R - R).max() < 1e-5
    for array in (cam.K, cam.dist, cam.R, cam.t, cam.center):
        assert not array.flags.writeable
    with pytest.raises(ValueError):
        cam.K[0, 0] = 1.0


def test_pickled_camera_is_equal_and_still_read_only(distorted_camera):
    import pickle

    again = pickle.loads(pickle.dumps(distorted_camera))
    assert again == distorted_camera and not again.R.flags.writeable
    np.testing.assert_array_equal(again.center, distorted_camera.center)


def test_skewed_intrinsics_project_and_unproject_consistently(distorted_camera, points_in_view):
    """cv2 ignores K[0, 1]; we apply the full K both ways, so rays still pass through the points."""
    K = distorted_camera.K.copy()
    K[0, 1] = 3.0
    cam = distorted_camera.replace(K=K)
    origins, dirs = cam.rays(cam.project(points_in_view))
    s = np.einsum("ij,ij->i", points_in_view - origins, dirs)
    np.testing.assert_allclose(origins + s[:, None] * dirs, points_in_view, atol=1e-6)
    ideal = cam.replace(dist=np.zeros(5))
    np.testing.assert_allclose(cam.undistort_points(cam.project(points_in_view)), ideal.project(points_in_view),
                               atol=1e-6)
