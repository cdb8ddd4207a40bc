import pytest
import numpy as np
import torch
from conftest import look_at_camera

from avatarpose_core.avatar.sampler import SamplerConfig, camera_pixel_rays, ray_aabb, stratified_samples

pytestmark = pytest.mark.usefixtures("single_thread")


def test_ray_aabb_hits_misses_and_starts_inside():
    o = torch.tensor([[-2.0, 0.0, 0.0], [-2.0, 2.0, 0.0], [0.0, 0.0, 0.0]])
    d = torch.tensor([[1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    t0, t1, hit = ray_aabb(o, d, torch.tensor([-1.0, -1.0, -1.0]), torch.tensor([1.0, 1.0, 1.0]))
    assert hit.tolist() == [True, False, True]
    assert torch.allclose(t0[[0, 2]], torch.tensor([1.0, 0.0])) and torch.allclose(t1[[0, 2]], torch.tensor([3.0, 1.0]))


def test_stratified_samples_respect_step_budget_and_interval():
    o = torch.zeros(3, 3)
    d = torch.tensor([[0.0, 0.0, 1.0]]).repeat(3, 1)
    t0 = torch.tensor([1.0, 1.0, 1.0])
    t1 = torch.tensor([1.1, 3.0, 1.001])
    cfg = SamplerConfig(min_step=0.005, max_samples=100)
    s = stratified_samples(o, d, t0, t1, torch.tensor([True, True, False]), cfg, torch.Generator().manual_seed(0))
    counts = torch.bincount(s.ray_index, minlength=3).tolist()
    assert counts == [20, 100, 0]  # 10 cm at 5 mm; 2 m capped at 100 samples (2 cm steps); a missed ray
    assert (s.delta >= 0.005 - 1e-7).all()
    assert (s.t >= 1.0).all() and (s.t[s.ray_index == 0] <= 1.1).all() and (s.t[s.ray_index == 1] <= 3.0).all()
    assert torch.allclose(s.points[:, 2], s.t)
    for r in (0, 1):  # sorted by depth within a ray, one sample per cell
        t = s.t[s.ray_index == r]
        assert (t[1:] > t[:-1]).all()
        assert torch.allclose(s.delta[s.ray_index == r].sum(), t1[r] - t0[r])


def test_pixel_rays_of_a_distorted_camera_reproject_to_their_pixels():
    cam = look_at_camera("cam0", [3.0, 0.5, 1.5], [0.0, 0.0, 1.0], 40, 30, 50.0, dist=(-0.2, 0.05, 0.001, -0.001, 0.0))
    pix = np.array([[0, 0], [39, 29], [20, 15], [5, 25]])
    o, d = camera_pixel_rays(cam, pix)
    X = (o + 2.5 * d).double().numpy()
    assert np.allclose(cam.project(X), pix, atol=1e-3)
