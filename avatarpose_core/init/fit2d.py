"""The paper's "SMPL fitted to 2D" baseline: SMPL parameters fitted to the 2D keypoints of every view.

Starts from a 3D fit (`smpl_fit.fit_smpl_to_joints`) and minimises the confidence-weighted, robust
(Geman-McClure) reprojection error over all views, with the same pose priors and temporal terms. Pixel
residuals are divided by the focal length and multiplied by the joint's depth, i.e. measured in metres at
the person, so the priors keep the weights they have in the 3D fit.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from avatarpose_core.cameras.camera import Camera
from avatarpose_core.cameras.torch_ops import camera_tensors, project_points, world_to_camera
from avatarpose_core.init.errors import InitError
from avatarpose_core.init.keypoint_skinning import KeypointSkinner
from avatarpose_core.init.smpl_fit import (
    ANGLE_PRIOR_INDEX, ANGLE_PRIOR_SIGN, ZERO_POSE_JOINTS, SMPLFit, SMPLFitConfig, _lbfgs)


@dataclass(frozen=True)
class Fit2DConfig:
    """Iterations, robustifier scale (metres at the person) and the priors of the 3D fit."""
    iterations: int = 40
    robust_sigma: float = 0.05
    priors: SMPLFitConfig = SMPLFitConfig()


def fit_smpl_to_2d(model, cameras: list[Camera], keypoints: np.ndarray, joint_set: str, init: SMPLFit,
                   config: Fit2DConfig = Fit2DConfig(), undistorted: bool = False) -> SMPLFit:
    """Refine a fit against 2D keypoints.

    Args:
        cameras: the V cameras; keypoints: (P, F, V, J, 3) rows (u, v, score) in each camera's (distorted)
            pixels, score 0 where unseen; init: a fit of the same P people and F frames (betas kept).
        undistorted: the keypoints are already undistorted (projection then skips the distortion).
    """
    kp2d = np.asarray(keypoints, dtype=np.float64)
    P, F = init.global_orient.shape[:2]
    if kp2d.ndim != 5 or kp2d.shape[:3] != (P, F, len(cameras)) or kp2d.shape[-1] != 3:
        raise InitError(f"2D fit: keypoints must have shape ({P}, {F}, {len(cameras)}, J, 3), got {kp2d.shape}")
    device, dtype = model.v_template.device, model.v_template.dtype
    tt = dict(device=device, dtype=dtype)
    skinner = KeypointSkinner(model, joint_set)
    cams = [camera_tensors(c, device=device, dtype=dtype) for c in cameras]
    uv = torch.as_tensor(np.nan_to_num(kp2d[..., :2]), **tt)
    conf = torch.as_tensor(np.where(np.isfinite(kp2d[..., :2]).all(-1), kp2d[..., 2], 0.0), **tt)
    focal = torch.tensor([0.5 * (c.K[0, 0] + c.K[1, 1]) for c in cameras], **tt)
    b = torch.as_tensor(init.betas, **tt)
    go = torch.as_tensor(init.global_orient, **tt).clone().requires_grad_(True)
    bp = torch.as_tensor(init.body_pose, **tt).clone().requires_grad_(True)
    tr = torch.as_tensor(init.transl, **tt).clone().requires_grad_(True)
    B, pri = P * F, config.priors
    sign = torch.tensor(ANGLE_PRIOR_SIGN, **tt)
    zero_idx = torch.tensor([3 * (j - 1) + k for j in ZERO_POSE_JOINTS for k in range(3)], device=device)
    bend_idx = torch.tensor([i - 3 for i in ANGLE_PRIOR_INDEX], device=device)

    def joints3d():
        return skinner(b.repeat_interleave(F, 0), go.reshape(B, 3), bp.reshape(B, 69),
                       tr.reshape(B, 3)).reshape(P, F, -1, 3)

    def loss_fn():
        X = joints3d()
        total = 0.0
        for v, cam in enumerate(cams):
            proj = project_points(X, cam.K, cam.R, cam.t, None if undistorted else cam.dist)   # (P, F, J, 2)
            depth = world_to_camera(X, cam.R, cam.t)[..., 2].detach().clamp_min(0.1)
            r2 = (((proj - uv[:, :, v]) / focal[v]) ** 2).sum(-1) * depth ** 2
            s2 = config.robust_sigma ** 2
            total = total + (conf[:, :, v] * s2 * r2 / (r2 + s2)).sum()
        loss = total / conf.sum().clamp_min(1e-6)
        loss = loss + pri.w_pose * (bp ** 2).sum() / B + pri.w_zero_pose * (bp[..., zero_idx] ** 2).sum() / B
        loss = loss + pri.w_angle_prior * (torch.exp(bp[..., bend_idx] * sign) ** 2).sum() / B
        if F >= 3:
            acc = X[:, 2:] - 2 * X[:, 1:-1] + X[:, :-2]
            loss = loss + pri.w_smooth * (acc ** 2).sum(-1).mean()
        return loss
    if conf.sum() > 0:
        _lbfgs([go, bp, tr], loss_fn, config.iterations)
    with torch.no_grad():
        X = joints3d()
    as_np = lambda t: t.detach().cpu().double().numpy()  # noqa: E731
    return SMPLFit(init.betas.copy(), as_np(go), as_np(bp), as_np(tr), as_np(X), np.full((P, F), np.nan))
