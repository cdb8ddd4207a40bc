"""A small synthetic capture for avatar tests: toy bodies with analytic avatars rendered from look-at
cameras by the layered renderer itself (ground truth with known geometry, no SMPL data needed)."""
from __future__ import annotations

import math

import numpy as np
import torch
from analytic_field import BlobField
from conftest import look_at_camera, toy_pose

from avatarpose_core.avatar.deformer import DeformerConfig, InverseLBSDeformer, pose_bodies
from avatarpose_core.avatar.occupancy import OccupancyConfig, OccupancyGrid
from avatarpose_core.avatar.person import PersonAvatar
from avatarpose_core.avatar.renderer import LayeredRenderer, RendererConfig
from avatarpose_core.avatar.sampler import SamplerConfig, camera_pixel_rays
from avatarpose_core.capture import MultiViewFrame, ViewFrame
from avatarpose_core.people import PeopleFrame, PersonPose


def blob_avatar(body, **field_kwargs) -> PersonAvatar:
    """A PersonAvatar with the analytic BlobField and an initialised (never updated) grid."""
    grid = OccupancyGrid(torch.tensor([0.0, 0.0, 0.0]), OccupancyConfig(resolution=48, half_extent=1.2))
    return PersonAvatar(BlobField.for_toy_body(**field_kwargs), grid, InverseLBSDeformer(DeformerConfig()))


def ring_cameras(count: int, radius: float = 3.0, width: int = 40, height: int = 48, focal: float = 60.0):
    cams = []
    for i in range(count):
        a = 2 * math.pi * i / count + 0.3
        cams.append(look_at_camera(f"cam{i}", [radius * math.cos(a), radius * math.sin(a), 1.2], [0.0, 0.0, 0.85],
                                   width, height, focal))
    return cams


def toy_capture(body, positions=((-0.25, 0.0), (0.25, 0.05)), cameras=None, num_frames: int = 1):
    """Frames, people frames and cameras of toy people at `positions`, imaged by the analytic avatars."""
    cameras = cameras or ring_cameras(4)
    renderer = LayeredRenderer(RendererConfig(sampler=SamplerConfig(min_step=0.01)))
    frames, people = [], []
    for f in range(num_frames):
        poses, bodies, avatars = [], [], []
        for tid, (x, y) in enumerate(positions):
            betas, go, bp, tr = toy_pose(x, y)
            bp = bp + 0.15 * math.sin(f + tid)  # a little motion
            bodies += pose_bodies(body, betas, go, bp, tr)
            poses.append(PersonPose(tid, np.zeros(10), go[0].numpy(), np.concatenate([bp[0].numpy(), np.zeros(63)]), tr[0].numpy(),
                                    np.zeros((3, 3))))
            av = blob_avatar(body)
            av.init_occupancy([bodies[-1]])
            avatars.append(av)
        views = {}
        for cam in cameras:
            o, d = camera_pixel_rays(cam)
            rgb, alpha = renderer.render_image(o, d, avatars, bodies)
            image = (rgb.clamp(0, 1).reshape(cam.height, cam.width, 3).numpy() * 255).round().astype(np.uint8)
            mask = (alpha.reshape(cam.height, cam.width).numpy() > 0.5).astype(np.uint8) * 255
            views[cam.name] = ViewFrame(cam, image, mask)
        frames.append(MultiViewFrame(f, f * 10**8, views))
        people.append(PeopleFrame(f, f * 10**8, poses))
    return frames, people, cameras
