import pytest
import torch
from conftest import look_at_camera, toy_pose
from scene_helpers import blob_avatar

from avatarpose_core.avatar.deformer import pose_bodies
from avatarpose_core.avatar.renderer import LayeredRenderer, RendererConfig
from avatarpose_core.avatar.sampler import SamplerConfig, camera_pixel_rays

pytestmark = pytest.mark.usefixtures("single_thread")


def rays(eye=(3.0, 0.0, 1.0), target=(0.0, 0.0, 0.8)):
    return camera_pixel_rays(look_at_camera("cam0", eye, target, 24, 32, 30.0))


def setup(toy_body, positions):
    avatars, bodies = [], []
    for x, y in positions:
        b = pose_bodies(toy_body, *toy_pose(x, y))
        a = blob_avatar(toy_body)
        a.init_occupancy(b)
        avatars.append(a)
        bodies += b
    return avatars, bodies


def dense_single_person(o, d, avatar, body, cfg: SamplerConfig):
    """Reference: every sample of every ray through the field (no skipping), NeRF compositing per ray."""
    from avatarpose_core.avatar.sampler import body_bounds, ray_aabb, stratified_samples
    lo, hi = body_bounds(body.vertices, cfg.margin)
    s = stratified_samples(o, d, *ray_aabb(o, d, lo, hi), cfg, jitter=False)
    sigma = torch.zeros(s.t.shape)
    rgb = torch.zeros(s.t.shape + (3,))
    canon, keep = avatar.deformer(s.points, body)
    sig_k, rgb_k = avatar.field(canon)
    sigma[keep], rgb[keep] = sig_k, rgb_k
    colour = torch.zeros(o.shape[0], 3)
    opacity = torch.zeros(o.shape[0])
    for r in range(o.shape[0]):
        m = s.ray_index == r
        if not m.any():
            continue
        alpha = 1 - torch.exp(-torch.relu(sigma[m]) * s.delta[m])
        T = torch.cumprod(torch.cat([torch.ones(1), 1 - alpha[:-1]]), 0)
        colour[r] = ((T * alpha)[:, None] * rgb[m]).sum(0)
        opacity[r] = (T * alpha).sum()
    return colour, opacity


def test_one_person_layered_equals_single_person_render(toy_body):
    avatars, bodies = setup(toy_body, [(0.0, 0.0)])
    o, d = rays()
    cfg = RendererConfig(sampler=SamplerConfig(min_step=0.01))
    out = LayeredRenderer(cfg).render(o, d, avatars, bodies)
    colour, opacity = dense_single_person(o, d, avatars[0], bodies[0], cfg.sampler)
    assert opacity.max() > 0.9  # the body is seen
    assert torch.allclose(out.opacity, opacity, atol=1e-4)
    assert torch.allclose(out.rgb, colour, atol=1e-4)  # black background: colour is premultiplied
    assert torch.allclose(out.person_opacity[:, 0], out.opacity)
    assert torch.allclose(out.opacity, torch.zeros_like(out.opacity).index_add(0, out.samples.ray_index,
                                                                             out.samples.weights))


def test_nearer_person_occludes_the_farther_one(toy_body):
    # camera on +x; person 0 at x = 0.6 (near), person 1 at x = -0.6 (far), on the same line of sight
    avatars, bodies = setup(toy_body, [(0.6, 0.0), (-0.6, 0.0)])
    o, d = rays(eye=(3.0, 0.0, 1.0), target=(0.0, 0.0, 0.9))
    renderer = LayeredRenderer(RendererConfig(sampler=SamplerConfig(min_step=0.01)))
    out = renderer.render(o, d, avatars, bodies)
    near_alone = renderer.render(o, d, avatars[:1], bodies[:1])
    far_alone = renderer.render(o, d, avatars[1:], bodies[1:])
    behind = (near_alone.opacity > 0.99) & (far_alone.opacity > 0.5)
    assert behind.sum() >= 5
    assert out.person_opacity[behind, 1].max() < 0.01
    assert torch.allclose(out.rgb[behind], near_alone.rgb[behind], atol=0.01)
    assert (out.depth[behind] < far_alone.depth[behind] - 0.5).all()
    assert torch.allclose(out.person_opacity.sum(1), out.opacity, atol=1e-5)


def test_background_colour_fills_empty_rays(toy_body):
    avatars, bodies = setup(toy_body, [(0.0, 0.0)])
    o, d = rays()
    out = LayeredRenderer(RendererConfig(background=(0.2, 0.4, 0.6))).render(o, d, avatars, bodies)
    empty = out.opacity < 1e-6
    assert empty.any()
    assert torch.allclose(out.rgb[empty], torch.tensor([0.2, 0.4, 0.6]).expand(int(empty.sum()), 3))
