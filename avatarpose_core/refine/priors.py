"""Pose priors and temporal terms of the pose stage (pure functions over batched SMPL parameters).

Shapes: body_pose (..., 69) axis-angle of SMPL's 23 body joints; sequences (F, P, D) frames first.
"""
from __future__ import annotations

import torch

#: SMPLify's angle prior: elbows (72-d pose indices 55, 58) and knees (12, 15), i.e. body-pose indices
#: 52, 55, 9, 12, with the signs that make bending them the wrong way expensive.
ANGLE_PRIOR_INDICES = (52, 55, 9, 12)
ANGLE_PRIOR_SIGNS = (1.0, -1.0, -1.0, -1.0)


def angle_prior(body_pose: torch.Tensor) -> torch.Tensor:
    """mean(exp(sign * theta)^2) over elbows and knees (SMPLify): steep for hyper-extension, flat for
    natural bending."""
    theta = body_pose[..., list(ANGLE_PRIOR_INDICES)]
    signs = theta.new_tensor(ANGLE_PRIOR_SIGNS)
    return torch.exp(signs * theta).pow(2).mean()


def pose_change(body_pose: torch.Tensor, body_pose0: torch.Tensor) -> torch.Tensor:
    """Squared change of the joint angles from the initial pose (the pose L2 regulariser), summed over the
    joints and averaged over people and frames: each joint is pulled back as hard as any other, so joints the
    images say little about (hands, feet) do not drift under Adam's per-parameter step sizes."""
    return (body_pose - body_pose0).pow(2).sum(-1).mean()


def velocity(x: torch.Tensor) -> torch.Tensor:
    """Mean squared first difference over frames of x (F, ...); zero for fewer than 2 frames."""
    if x.shape[0] < 2:
        return x.sum() * 0.0
    return (x[1:] - x[:-1]).pow(2).sum(-1).mean()


def acceleration(x: torch.Tensor) -> torch.Tensor:
    """Mean squared second difference over frames of x (F, ...); zero for fewer than 3 frames."""
    if x.shape[0] < 3:
        return x.sum() * 0.0
    return (x[2:] - 2.0 * x[1:-1] + x[:-2]).pow(2).sum(-1).mean()


def rotation_matrices(axis_angle: torch.Tensor) -> torch.Tensor:
    """Rodrigues: axis-angle (..., 3) -> flattened rotation matrices (..., 9), smooth at zero."""
    angle = axis_angle.pow(2).sum(-1, keepdim=True).add(1e-12).sqrt()
    k = axis_angle / angle
    x, y, z = k.unbind(-1)
    zero = torch.zeros_like(x)
    K = torch.stack([zero, -z, y, z, zero, -x, -y, x, zero], -1).reshape(*k.shape[:-1], 3, 3)
    eye = torch.eye(3, dtype=axis_angle.dtype, device=axis_angle.device)
    s, c = torch.sin(angle)[..., None], torch.cos(angle)[..., None]
    R = eye + s * K + (1.0 - c) * (K @ K)
    return R.reshape(*k.shape[:-1], 9)


def temporal_terms(global_orient: torch.Tensor, body_pose: torch.Tensor, transl: torch.Tensor
                   ) -> tuple[torch.Tensor, torch.Tensor]:
    """Velocity and acceleration terms summed over translation (metres), root orientation and joint
    rotations (all (F, P, D)). Rotations are compared as matrices, so an axis-angle that wraps near pi
    between frames costs nothing; root orientation is smoothed too (the release's key typo left it out)."""
    frames, people = body_pose.shape[:2]
    root = rotation_matrices(global_orient)
    joints = rotation_matrices(body_pose.reshape(frames, people, -1, 3)).reshape(frames, people, -1)
    parts = (transl, root, joints)
    return sum(velocity(p) for p in parts), sum(acceleration(p) for p in parts)
