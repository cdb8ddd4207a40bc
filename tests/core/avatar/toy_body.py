"""A tiny skinned body behind the BodyModel interface, for tests that must not depend on SMPL data.

Three joints (pelvis, left hip, right hip) as in SMPL's first three, a torso capsule on the pelvis and
two leg capsules on the hips (blended near the hips), Y up, left at +x. One shape coefficient scales
the body. forward(betas (B,1), global_orient (B,3), body_pose (B,6), transl (B,3)) -> vertices,
joints, joint_transforms (B,3,4,4) with translation folded in, as the real model returns.
"""
from __future__ import annotations

from dataclasses import dataclass

import math

import torch
from smplx.lbs import batch_rigid_transform, batch_rodrigues


@dataclass
class ToyOutput:
    vertices: torch.Tensor
    joints: torch.Tensor
    joint_transforms: torch.Tensor


def _capsule(center_top, length: float, radius: float, spacing: float = 0.015) -> torch.Tensor:
    """Surface points of a vertical cylinder from center_top downwards, with flat end caps."""
    n_around = max(8, int(2 * math.pi * radius / spacing))
    n_along = max(2, int(length / spacing))
    a = torch.linspace(0, 2 * math.pi, n_around + 1)[:-1]
    y = torch.linspace(0, -length, n_along)
    A, Y = torch.meshgrid(a, y, indexing="ij")
    side = torch.stack([radius * torch.cos(A), Y, radius * torch.sin(A)], -1).reshape(-1, 3)
    caps = []
    for yy in (0.0, -length):
        for r in torch.arange(spacing, radius, spacing):
            m = max(6, int(2 * math.pi * r / spacing))
            b = torch.linspace(0, 2 * math.pi, m + 1)[:-1]
            caps.append(torch.stack([r * torch.cos(b), torch.full_like(b, yy), r * torch.sin(b)], -1))
    return torch.cat([side] + caps) + torch.tensor(center_top)


class ToyBody(torch.nn.Module):
    num_betas = 1

    def __init__(self):
        super().__init__()
        torso = _capsule([0.0, 0.55, 0.0], 0.6, 0.13)
        left = _capsule([0.1, 0.0, 0.0], 0.8, 0.065)
        right = _capsule([-0.1, 0.0, 0.0], 0.8, 0.065)
        v = torch.cat([torso, left, right])
        w = torch.zeros(v.shape[0], 3)
        w[: len(torso), 0] = 1.0
        for j, leg in ((1, left), (2, right)):
            sl = slice(len(torso) + (0 if j == 1 else len(left)), len(torso) + len(left) + (0 if j == 1 else len(right)))
            blend = ((-leg[:, 1]) / 0.1).clamp(0.0, 1.0)  # 0 at the hip, 1 a decimetre below
            w[sl, j] = 0.5 + 0.5 * blend
            w[sl, 0] = 0.5 - 0.5 * blend
        self.register_buffer("v_template", v)
        self.register_buffer("lbs_weights", w)
        self.register_buffer("rest_joints_template", torch.tensor([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [-0.1, 0.0, 0.0]]))
        self.register_buffer("parents", torch.tensor([-1, 0, 0]))
        self.faces = torch.zeros(0, 3, dtype=torch.long)

    def rest_vertices(self, betas: torch.Tensor) -> torch.Tensor:
        return self.v_template * (1.0 + 0.1 * betas[:, :1, None])

    def forward(self, betas, global_orient, body_pose, transl) -> ToyOutput:
        batch = global_orient.shape[0]
        scale = 1.0 + 0.1 * betas[:, :1, None]
        rest = self.v_template * scale
        rest_joints = self.rest_joints_template * scale
        full = torch.cat([global_orient, body_pose], 1).reshape(-1, 3)
        rot = batch_rodrigues(full).reshape(batch, 3, 3, 3)
        joints, A = batch_rigid_transform(rot, rest_joints, self.parents, dtype=rot.dtype)
        offset = torch.zeros_like(A)
        offset[..., :3, 3] = transl[:, None]
        A = A + offset
        blended = torch.einsum("vj,bjik->bvik", self.lbs_weights, A)
        verts = torch.einsum("bvij,bvj->bvi", blended[..., :3, :3], rest) + blended[..., :3, 3]
        return ToyOutput(verts, joints + transl[:, None], A)


def z_up_orient(batch: int = 1) -> torch.Tensor:
    """global_orient that turns SMPL's Y-up canonical space into the Z-up world (rotate +90 deg about x)."""
    return torch.tensor([[math.pi / 2, 0.0, 0.0]]).repeat(batch, 1)
