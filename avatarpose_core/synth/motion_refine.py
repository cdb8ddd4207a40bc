"""Joint-position refinement of retargeted SMPL poses (torch, Adam, device-agnostic).

After rotation transfer the SMPL joints already follow the BVH bone directions; what is left are the
joints with several children (pelvis, upper spine), whose fit is a compromise, and the placement of
people relative to each other where they touch. This pulls every person's joints onto the length-
normalised BVH targets, keeps the inter-person offsets of joints that touch in the capture, and stays
close to the transferred rotations.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from smplx.lbs import batch_rigid_transform, batch_rodrigues


@dataclass(frozen=True)
class RefineConfig:
    """Adam refinement. Weights are relative to the joint term (squared metres)."""

    iterations: int = 120
    learning_rate: float = 0.01
    pose_prior_weight: float = 1e-3  # squared radians from the transferred rotations
    contact_weight: float = 0.3  # inter-person offsets of touching joints (see RetargetConfig)
    smooth_weight: float = 0.1  # squared joint acceleration (m / frame^2)


@dataclass(frozen=True)
class ContactPairs:
    """Joint pairs of two people to keep at the captured offset.

    Attributes:
        person_a, joint_a, person_b, joint_b: (K,) indices.
        weight: (K, T) 1 where the pair touches in the capture, else 0.
        offset: (K, T, 3) wanted x[person_a, joint_a] - x[person_b, joint_b], metres.
    """

    person_a: np.ndarray
    joint_a: np.ndarray
    person_b: np.ndarray
    joint_b: np.ndarray
    weight: np.ndarray
    offset: np.ndarray

    @property
    def count(self) -> int:
        return int(self.person_a.shape[0])


def posed_joints(rest_joints: torch.Tensor, parents: torch.Tensor, poses: torch.Tensor,
                 transl: torch.Tensor) -> torch.Tensor:
    """SMPL joints in the world (P, T, 24, 3), the same maths as the body model's forward.

    Args:
        rest_joints: (P, 24, 3) rest joints per person; parents: (24,) long.
        poses: (P, T, 24, 3) axis-angle, root first; transl: (P, T, 3).
    """
    P, T = poses.shape[:2]
    rot = batch_rodrigues(poses.reshape(-1, 3)).reshape(P * T, 24, 3, 3)
    rest = rest_joints[:, None].expand(P, T, 24, 3).reshape(P * T, 24, 3)
    joints, _ = batch_rigid_transform(rot, rest, parents, dtype=poses.dtype)
    return joints.reshape(P, T, 24, 3) + transl[:, :, None]


def refine_poses(rest_joints: np.ndarray, parents: np.ndarray, poses: np.ndarray, transl: np.ndarray,
                 targets: np.ndarray, contacts: ContactPairs | None = None,
                 config: RefineConfig = RefineConfig(), device: str | torch.device = "cpu"
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Refine poses (P, T, 24, 3) and translations (P, T, 3) towards joint targets (P, T, 24, 3).

    NaN targets are ignored. Returns the refined (poses, transl) as float64 numpy arrays.
    """
    f32 = dict(dtype=torch.float32, device=device)
    rest = torch.as_tensor(rest_joints, **f32)
    par = torch.as_tensor(parents, dtype=torch.long, device=device)
    pose0 = torch.as_tensor(poses, **f32)
    pose = pose0.clone().requires_grad_(True)
    trans = torch.as_tensor(transl, **f32).clone().requires_grad_(True)
    mask = torch.as_tensor(np.isfinite(targets[..., 0]), device=device)
    goal = torch.as_tensor(np.nan_to_num(targets), **f32)
    if contacts is not None and contacts.count:
        idx = {k: torch.as_tensor(getattr(contacts, k), dtype=torch.long, device=device)
               for k in ("person_a", "joint_a", "person_b", "joint_b")}
        c_weight = torch.as_tensor(contacts.weight, **f32)
        c_offset = torch.as_tensor(contacts.offset, **f32)
    optimiser = torch.optim.Adam([pose, trans], lr=config.learning_rate)
    T = poses.shape[1]
    for _ in range(config.iterations):
        optimiser.zero_grad()
        joints = posed_joints(rest, par, pose, trans)
        loss = ((joints - goal) ** 2).sum(-1)[mask].mean()
        loss = loss + config.pose_prior_weight * ((pose - pose0) ** 2).sum(-1).mean()
        if T >= 3:
            accel = joints[:, 2:] - 2 * joints[:, 1:-1] + joints[:, :-2]
            loss = loss + config.smooth_weight * (accel ** 2).sum(-1).mean()
        if contacts is not None and contacts.count:
            a = joints[idx["person_a"], :, idx["joint_a"]]
            b = joints[idx["person_b"], :, idx["joint_b"]]
            err = (((a - b) - c_offset) ** 2).sum(-1)
            loss = loss + config.contact_weight * (err * c_weight).sum() / c_weight.sum().clamp(min=1.0)
        loss.backward()
        optimiser.step()
    return pose.detach().cpu().double().numpy(), trans.detach().cpu().double().numpy()
