"""Linear blend skinning as pure batched functions, returning the per-joint transforms as well.

smplx's `lbs` returns only vertices and joints; avatars need the "A" matrices too (to pose and unpose
points), so this module assembles the same computation from smplx's own building blocks and keeps the
transforms. B: batch, V: vertices, J: joints (24), P: pose-corrective basis size.
"""
from __future__ import annotations

import torch
from smplx.lbs import batch_rigid_transform, batch_rodrigues
from torch import Tensor


def shaped_vertices(betas: Tensor, v_template: Tensor, shapedirs: Tensor) -> Tensor:
    """Rest-pose vertices of each shape.

    Args:
        betas: (B, K) shape coefficients.
        v_template: (V, 3) mean shape.
        shapedirs: (V, 3, K) shape basis.
    Returns:
        (B, V, 3).
    """
    # A plain (B,K) x (K,3V) product: smplx's einsum is much slower on CPU.
    offsets = torch.nn.functional.linear(betas, shapedirs.reshape(-1, shapedirs.shape[-1]))
    return v_template + offsets.reshape(betas.shape[0], -1, 3)


def skin_points(points: Tensor, weights: Tensor, transforms: Tensor) -> Tensor:
    """Apply blended rigid transforms: x' = sum_k w_k A_k [x; 1].

    Args:
        points: (B, N, 3) rest-space points.
        weights: (N, J) or (B, N, J) skinning weights.
        transforms: (B, J, 4, 4) per-joint transforms.
    Returns:
        (B, N, 3) posed points.
    """
    batch, num_joints = transforms.shape[:2]
    if weights.dim() == 2:
        weights = weights.unsqueeze(0).expand(batch, -1, -1)
    # Blend only the top 3x4 block and apply it elementwise: tiny batched matmuls and slices of big
    # tensors are what make LBS slow on CPU, in the backward pass most of all.
    top = transforms[:, :, :3, :].reshape(batch, num_joints, 12)
    blended = torch.matmul(weights, top).reshape(batch, -1, 3, 4)
    homogeneous = torch.cat([points, torch.ones_like(points[..., :1])], dim=-1)
    return (blended * homogeneous.unsqueeze(-2)).sum(-1)


def skin_with_transforms(
    betas: Tensor,
    full_pose: Tensor,
    transl: Tensor,
    v_template: Tensor,
    shapedirs: Tensor,
    posedirs: Tensor,
    J_regressor: Tensor,
    parents: Tensor,
    lbs_weights: Tensor,
) -> tuple[Tensor, Tensor, Tensor]:
    """SMPL forward kinematics and skinning, the same maths as `smplx.lbs.lbs` plus the transforms.

    Args:
        betas: (B, K) shape coefficients.
        full_pose: (B, J*3) axis-angle, root first (global_orient then body_pose).
        transl: (B, 3) translation added to everything.
        v_template: (V, 3); shapedirs: (V, 3, K); posedirs: (P, V*3) as smplx stores them (P = 0: none);
        J_regressor: (J, V); parents: (J,) long with parents[0] = -1; lbs_weights: (V, J).
    Returns:
        vertices (B, V, 3), joints (B, J, 3) and transforms (B, J, 4, 4): the LBS "A" matrices with the
        translation folded in, so `skin_points(rest + pose_offsets, lbs_weights, transforms) == vertices`
        (pose_offsets are zero for a model without pose correctives).
    """
    batch = max(betas.shape[0], full_pose.shape[0])
    if betas.shape[0] != batch:
        betas = betas.expand(batch, -1)
    v_shaped = shaped_vertices(betas, v_template, shapedirs)
    rest_joints = torch.matmul(J_regressor, v_shaped)
    rot_mats = batch_rodrigues(full_pose.reshape(-1, 3)).reshape(batch, -1, 3, 3)
    ident = torch.eye(3, dtype=rot_mats.dtype, device=rot_mats.device)
    if posedirs.shape[0] > 0:
        pose_feature = (rot_mats[:, 1:] - ident).reshape(batch, -1)
        v_posed = v_shaped + torch.matmul(pose_feature, posedirs).reshape(batch, -1, 3)
    else:  # no pose correctives
        v_posed = v_shaped
    joints, transforms = batch_rigid_transform(rot_mats, rest_joints, parents, dtype=rot_mats.dtype)
    offset = torch.zeros_like(transforms)
    offset[..., :3, 3] = transl.unsqueeze(1)
    transforms = transforms + offset
    vertices = skin_points(v_posed, lbs_weights, transforms)
    return vertices, joints + transl.unsqueeze(1), transforms
