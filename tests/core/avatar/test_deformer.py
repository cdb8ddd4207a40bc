import pytest
import math

import torch
from analytic_field import BlobField
from conftest import look_at_camera, toy_pose
from scene_helpers import blob_avatar

from avatarpose_core.avatar.deformer import (DeformerConfig, InverseLBSDeformer, canonical_vertices, da_pose,
                                             pose_bodies)
from avatarpose_core.avatar.encoding import HashGridConfig
from avatarpose_core.avatar.field import FieldConfig
from avatarpose_core.avatar.person import AvatarConfig, PersonAvatar
from avatarpose_core.avatar.renderer import LayeredRenderer
from avatarpose_core.avatar.sampler import camera_pixel_rays

pytestmark = pytest.mark.usefixtures("single_thread")


def posed(body, x=0.0, requires_grad=False, bend=0.4):
    betas, go, bp, tr = toy_pose(x, 0.0, requires_grad=False)
    bp = bp.clone()
    bp[0, 0] = bend  # left hip flexion
    bp[0, 5] = -0.3
    return tuple(t.clone().requires_grad_(requires_grad) for t in (betas + 0.5, go, bp, tr))


def test_da_pose_spreads_both_legs_outwards(toy_body):
    canon = canonical_vertices(toy_body, torch.zeros(1, 1), math.pi / 6)[0]
    feet = canon[canon[:, 1] < -0.6]
    assert feet[feet[:, 0] > 0, 0].mean() > 0.4 and feet[feet[:, 0] < 0, 0].mean() < -0.4
    assert da_pose(24, 0.5).shape == (1, 69)


def test_inverse_lbs_maps_posed_vertices_to_canonical_ones(toy_body):
    params = posed(toy_body)
    body = pose_bodies(toy_body, *params)[0]
    canon = canonical_vertices(toy_body, params[0], math.pi / 6)[0]
    for k in (1, 4):
        x_c, keep = InverseLBSDeformer(DeformerConfig(k=k))(body.vertices.detach(), body)
        assert keep.numel() == body.vertices.shape[0]
        assert (x_c - canon).norm(dim=-1).max() < (1e-4 if k == 1 else 5e-3)


def test_points_far_from_the_body_are_invalid(toy_body):
    body = pose_bodies(toy_body, *posed(toy_body))[0]
    v = body.vertices.detach()
    far = torch.stack([v[0] + torch.tensor([0.0, 0.0, 2.0]), v[0] + torch.tensor([0.3, 0.3, 0.0])])
    near = v[:1] + 0.01
    _, keep = InverseLBSDeformer()(torch.cat([far, near]), body)
    assert keep.tolist() == [2]


def pixel_loss(avatar, body_model, params, target=None):
    cam = look_at_camera("cam0", [2.5, 0.4, 1.0], [0.0, 0.0, 0.7], 24, 32, 40.0)
    o, d = camera_pixel_rays(cam)
    out = LayeredRenderer().render(o, d, [avatar], pose_bodies(body_model, *params))
    if target is None:
        return out
    return ((out.rgb - target.rgb.detach()) ** 2).mean() + ((out.opacity - target.opacity.detach()) ** 2).mean()


def test_pixel_loss_gradients_reach_every_pose_parameter(toy_body):
    torch.manual_seed(0)
    cfg = AvatarConfig(field=FieldConfig(encoding=HashGridConfig(levels=4, log2_hashmap_size=12, init_scale=1.0)))
    avatar = PersonAvatar.create(toy_body, torch.zeros(1), cfg)
    params = posed(toy_body, requires_grad=True)
    avatar.init_occupancy(pose_bodies(toy_body, *[p.detach() for p in params]))
    out = pixel_loss(avatar, toy_body, params)
    (out.rgb.mean() + out.opacity.mean()).backward()
    for name, p in zip(("betas", "global_orient", "body_pose", "transl"), params):
        assert p.grad is not None and torch.isfinite(p.grad).all() and p.grad.abs().sum() > 0, name


def test_pose_gradient_points_back_to_the_true_pose(toy_body):
    avatar = blob_avatar(toy_body)
    truth = posed(toy_body, x=0.0)
    avatar.init_occupancy(pose_bodies(toy_body, *truth))
    target = pixel_loss(avatar, toy_body, truth)
    shifted = posed(toy_body, x=0.04, requires_grad=True)
    loss = pixel_loss(avatar, toy_body, shifted, target)
    loss.backward()
    assert shifted[3].grad[0, 0] > 0  # descending moves the body back towards x = 0
    assert isinstance(avatar.field, BlobField)


def test_pose_gradients_through_the_bundled_body_model():
    from avatarpose_core.body import load_body_model

    body_model = load_body_model()
    torch.manual_seed(0)
    betas = torch.zeros(1, 10)
    params = [betas.clone(), torch.tensor([[math.pi / 2, 0.0, 0.0]]), torch.zeros(1, 69) + 0.05,
              torch.tensor([[0.0, 0.0, 1.0]])]
    params = [p.requires_grad_(True) for p in params]
    cfg = AvatarConfig(field=FieldConfig(encoding=HashGridConfig(levels=4, log2_hashmap_size=12, init_scale=1.0)))
    avatar = PersonAvatar.create(body_model, betas[0], cfg)
    bodies = pose_bodies(body_model, *params)
    avatar.init_occupancy([b.detached() for b in bodies])
    cam = look_at_camera("cam0", [3.0, 0.0, 1.0], [0.0, 0.0, 1.0], 24, 32, 40.0)
    o, d = camera_pixel_rays(cam)
    out = LayeredRenderer().render(o, d, [avatar], bodies)
    assert out.opacity.max() > 0.5
    (out.rgb.mean() + out.opacity.mean()).backward()
    for name, p in zip(("betas", "global_orient", "body_pose", "transl"), params):
        assert p.grad is not None and torch.isfinite(p.grad).all() and p.grad.abs().sum() > 0, name
    # the posed vertices map back onto the canonical Da-pose body
    x_c, keep = InverseLBSDeformer()(bodies[0].vertices.detach(), bodies[0])
    canon = canonical_vertices(body_model, betas, math.pi / 6)[0]
    assert keep.numel() == canon.shape[0] and (x_c - canon).norm(dim=-1).max() < 1e-3
