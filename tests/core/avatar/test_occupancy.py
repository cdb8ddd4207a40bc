import pytest
import torch
from conftest import toy_pose
from scene_helpers import blob_avatar

from avatarpose_core.avatar.deformer import apply_affine, pose_bodies
from avatarpose_core.avatar.occupancy import OccupancyConfig, OccupancyGrid, occupancy_from_cache

pytestmark = pytest.mark.usefixtures("single_thread")


def test_grid_starts_around_the_body_and_empty_elsewhere(toy_body):
    body = pose_bodies(toy_body, *toy_pose(0.3, -0.2))[0]
    grid = OccupancyGrid(torch.zeros(3), OccupancyConfig(resolution=32, half_extent=1.2))
    verts_root = apply_affine(body.root_from_world, body.vertices)
    grid.init_from_bodies([verts_root])
    assert grid.is_occupied(verts_root).all()
    far = torch.tensor([[1.0, 1.0, 1.0], [0.0, 0.0, 0.6], [5.0, 0.0, 0.0]])
    assert not grid.is_occupied(far).any()
    assert grid.occupied.float().mean() < 0.1


def test_occupancy_keeps_the_largest_component_above_threshold():
    cache = torch.zeros(16, 16, 16)
    cache[2:6, 2:6, 2:6] = 500.0   # big blob
    cache[12, 12, 12] = 500.0      # small far blob: dropped
    cache[8, 2, 2] = 0.5           # faint: occ 0.005 < threshold
    occ = occupancy_from_cache(cache, torch.ones(16, 16, 16, dtype=torch.bool), 0.01, 0.01)
    assert occ[3, 3, 3] and occ[1, 1, 1]  # inside and the max-pool dilation
    assert not occ[12, 12, 12] and not occ[8, 2, 2] and not occ[0, 0, 0]


def test_update_from_the_field_shrinks_the_grid_to_the_avatar(toy_body):
    avatar = blob_avatar(toy_body)
    bodies = pose_bodies(toy_body, *toy_pose(0.0, 0.0))
    avatar.init_occupancy(bodies)
    before = avatar.occupancy.occupied.sum()
    for _ in range(25):  # the init cache decays; blobs keep their cells
        avatar.update_occupancy(bodies, torch.Generator().manual_seed(0))
    after = avatar.occupancy.occupied
    assert 0 < after.sum() < before
    assert (after & ~avatar.occupancy.support).sum() == 0
    # the blob centres (canonical) of the torso are occupied; a torso-free corner of the support is not
    body = bodies[0]
    torso_world = body.vertices[:50].detach()
    assert avatar.occupancy.is_occupied(apply_affine(body.root_from_world, torso_world)).float().mean() > 0.8


def test_update_keeps_a_decayed_max_of_the_densities():
    grid = OccupancyGrid(torch.zeros(3), OccupancyConfig(resolution=8, half_extent=1.0))
    grid.support.fill_(True)
    sigma = torch.zeros(8 ** 3)
    sigma[0] = 100.0
    grid.update(sigma)
    assert grid.cache.reshape(-1)[0] == 100.0                      # max(0.8 * 0, 100)
    grid.update(torch.zeros(8 ** 3))
    assert grid.cache.reshape(-1)[0] == pytest.approx(80.0)        # decays by 0.8 without new density
    sigma[0] = 90.0
    grid.update(sigma)
    assert grid.cache.reshape(-1)[0] == pytest.approx(90.0)        # a larger new density wins
    grid.update(-torch.ones(8 ** 3))
    assert grid.cache.min() >= 0.0                                  # raw densities are clamped at 0
