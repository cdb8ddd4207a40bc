import pytest
import torch
from conftest import toy_pose
from scene_helpers import blob_avatar

from avatarpose_core.avatar import losses
from avatarpose_core.avatar.deformer import pose_bodies
from avatarpose_core.avatar.renderer import LayeredRenderer, RendererConfig
from avatarpose_core.avatar.sampler import SamplerConfig

pytestmark = pytest.mark.usefixtures("single_thread")


def test_hard_surface_is_zero_at_binary_values_and_positive_between():
    assert abs(float(losses.hard_surface(torch.tensor([0.0, 1.0])))) < 1e-5
    assert float(losses.hard_surface(torch.tensor([0.5]))) > 0.05


def test_opacity_losses_on_probabilities():
    mask = torch.tensor([1.0, 0.0])
    good, bad = torch.tensor([0.99, 0.01]), torch.tensor([0.01, 0.99])
    for kind in ("mse", "bce"):
        assert losses.opacity_loss(good, mask, kind) < 0.02 < losses.opacity_loss(bad, mask, kind)
    # a true BCE on probabilities keeps growing where the release's logits-BCE on probabilities saturates
    assert losses.opacity_loss(torch.tensor([1e-3]), torch.tensor([1.0]), "bce") > 6.0


def test_layer_entropy_prefers_one_owner_per_pixel():
    one_owner = torch.tensor([[1.0, 0.0], [0.0, 1.0]])
    shared = torch.tensor([[0.5, 0.5], [0.5, 0.5]])
    assert losses.layer_entropy(one_owner) < 1e-4 < losses.layer_entropy(shared)


def collision_of(toy_body, x0, x1, requires_grad=False):
    """Two toy people whose torsos (radius 13 cm) stand |x1 - x0| apart along x."""
    params = [toy_pose(x0, 0.0, requires_grad=requires_grad), toy_pose(x1, 0.0, requires_grad=requires_grad)]
    bodies = [pose_bodies(toy_body, *p)[0] for p in params]
    avatars = [blob_avatar(toy_body, radius=0.16) for _ in bodies]  # densities reach 3 cm out
    for a, b in zip(avatars, bodies):
        a.init_occupancy([b])
    # rays along the line joining the two people, through their torsos
    o = torch.tensor([[3.0, 0.0, z] for z in (1.0, 1.1, 1.2, 1.3)])
    d = torch.tensor([[-1.0, 0.0, 0.0]]).repeat(4, 1)
    out = LayeredRenderer(RendererConfig(sampler=SamplerConfig(min_step=0.01))).render(o, d, avatars, bodies)
    return losses.collision_loss(out.samples, avatars, bodies), params


def test_collision_loss_is_positive_for_overlap_and_pushes_people_apart(toy_body):
    apart, _ = collision_of(toy_body, -0.5, 0.5)
    assert float(apart) == 0.0
    overlap, params = collision_of(toy_body, -0.11, 0.11, requires_grad=True)
    assert float(overlap.detach()) > 0.01
    overlap.backward()
    gx0, gx1 = params[0][3].grad[0, 0], params[1][3].grad[0, 0]
    assert gx0 > 0 and gx1 < 0  # descent moves person 0 to -x and person 1 to +x


def test_collision_loss_is_symmetric_in_the_people(toy_body):
    a, _ = collision_of(toy_body, -0.11, 0.11)
    b, _ = collision_of(toy_body, 0.11, -0.11)
    assert torch.allclose(a, b, rtol=1e-3)
