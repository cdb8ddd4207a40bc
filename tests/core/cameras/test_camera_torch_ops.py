"""torch camera ops: equal to the numpy Camera, differentiable (gradcheck), batched over cameras."""
import cv2
import numpy as np
import torch

from avatarpose_core.cameras import Camera
from avatarpose_core.cameras.torch_ops import camera_tensors, pixel_rays, project_points, undistort


def test_project_points_equals_numpy(distorted_camera, points_in_view):
    ct = camera_tensors(distorted_camera, dtype=torch.float64)
    uv = project_points(torch.from_numpy(points_in_view), ct.K, ct.R, ct.t, ct.dist)
    np.testing.assert_allclose(uv.numpy(), distorted_camera.project(points_in_view), atol=1e-9)
    uv32 = camera_tensors(distorted_camera).project(torch.from_numpy(points_in_view).float())
    assert uv32.dtype == torch.float32
    np.testing.assert_allclose(uv32.numpy(), distorted_camera.project(points_in_view), atol=2e-3)


def test_project_points_gradcheck(distorted_camera, points_in_view):
    ct = camera_tensors(distorted_camera, dtype=torch.float64)
    inputs = [torch.from_numpy(points_in_view[:6]).clone(), ct.K.clone(), ct.R.clone(), ct.t.clone(),
              ct.dist.clone()]
    for x in inputs:
        x.requires_grad_(True)
    assert torch.autograd.gradcheck(project_points, inputs, eps=1e-6, atol=1e-5)


def test_pixel_rays_gradcheck(distorted_camera, points_in_view):
    ct = camera_tensors(distorted_camera, dtype=torch.float64)
    uv = torch.from_numpy(distorted_camera.project(points_in_view[:5])).requires_grad_(True)
    t = ct.t.clone().requires_grad_(True)
    dist = ct.dist.clone().requires_grad_(True)
    assert torch.autograd.gradcheck(lambda uv, t, d: pixel_rays(ct.K, ct.R, t, d, uv), [uv, t, dist],
                                    eps=1e-6, atol=1e-6)


def test_pixel_rays_match_cv2_undistort_points(distorted_camera, points_in_view):
    cam = distorted_camera
    uv = cam.project(points_in_view)
    ct = camera_tensors(cam, dtype=torch.float64)
    origins, dirs = pixel_rays(ct.K, ct.R, ct.t, ct.dist, torch.from_numpy(uv), iterations=5)
    d_cam = dirs.numpy() @ cam.R.T
    expected = cv2.undistortPoints(uv.reshape(-1, 1, 2), cam.K, cam.dist).reshape(-1, 2)  # 5 iterations
    np.testing.assert_allclose(d_cam[:, :2] / d_cam[:, 2:], expected, atol=1e-10)
    np.testing.assert_allclose(origins.numpy(), np.broadcast_to(cam.center, origins.shape), atol=1e-12)
    # with the default iterations the rays hit the points
    origins, dirs = ct.rays(torch.from_numpy(uv))
    o, d = origins.numpy(), dirs.numpy()
    s = np.einsum("ij,ij->i", points_in_view - o, d)
    assert np.abs(o + s[:, None] * d - points_in_view).max() < 1e-4


def test_undistort_without_distortion_is_identity():
    xy = torch.randn(4, 2)
    assert torch.equal(undistort(xy, None), xy)


def test_batched_over_cameras(distorted_camera, points_in_view):
    """(C, N, 3) points into C cameras, and (N, 3) points broadcast into all of them."""
    other = Camera(name="cam1", K=distorted_camera.K, dist=np.zeros(5),
                   R=cv2.Rodrigues(np.array([0.0, 0.3, 0.0]))[0], t=[0.0, 0.0, 4.0], width=640, height=480)
    ct = camera_tensors({"cam0": distorted_camera, "cam1": other}, dtype=torch.float64)
    assert ct.K.shape == (2, 3, 3) and ct.dist.shape == (2, 5)
    X = torch.from_numpy(points_in_view)
    uv = ct.project(X[None])
    assert uv.shape == (2, len(X), 2)
    np.testing.assert_allclose(uv[0].numpy(), distorted_camera.project(points_in_view), atol=1e-9)
    np.testing.assert_allclose(uv[1].numpy(), other.project(points_in_view), atol=1e-9)
    origins, dirs = ct.rays(uv)
    assert origins.shape == dirs.shape == (2, len(X), 3)
    np.testing.assert_allclose(origins[1, 0].numpy(), other.center, atol=1e-12)
