"""The 2D detections of each refined person, and their reprojection term in the pose stage.

Beyond the paper: its pose stage looks at images and masks only, so a limb further from its image than
the avatar's 5 cm shell gets no gradient, and a short CPU schedule lets poorly seen joints drift. Keeping
the detector's evidence in the objective (as the init stage's 2D fit does: confidence-weighted
Geman-McClure on the residual in metres at the person) anchors every joint every step, while colour and
silhouette refine within the shell. Switch it off with `PoseLossWeights.keypoints = 0`.

Detections are anonymous; each view's detections are matched to the people by projecting the initial
fits' keypoints (Hungarian on the mean pixel distance, gated).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np
import torch
from scipy.optimize import linear_sum_assignment

from avatarpose_core.cameras.torch_ops import camera_tensors, project_points, world_to_camera
from avatarpose_core.capture import MultiViewFrame
from avatarpose_core.init.keypoint_skinning import KeypointSkinner
from avatarpose_core.refine.parameters import PoseTensors


@dataclass
class KeypointTargets:
    """uv (C, F, P, J, 2) pixels and conf (C, F, P, J) (0: no matched detection) per camera, the cameras'
    tensors and the skinner of the detector's joint set."""

    cameras: list[str]
    uv: torch.Tensor
    conf: torch.Tensor
    camera_tensors: list
    focal: torch.Tensor
    skinner: KeypointSkinner


def _skeleton(frames: Sequence[MultiViewFrame]) -> str | None:
    for frame in frames:
        for view in frame.views.values():
            for kp in view.keypoints:
                return kp.skeleton
    return None


def keypoints3d(skinner: KeypointSkinner, poses: PoseTensors) -> torch.Tensor:
    """(F, P, J, 3) keypoints of the detector's joint set."""
    F, P = poses.body_pose.shape[:2]
    nb = skinner.model.num_betas
    out = skinner(poses.betas.reshape(F * P, -1)[:, :nb], poses.global_orient.reshape(F * P, 3),
                  poses.body_pose.reshape(F * P, -1), poses.transl.reshape(F * P, 3))
    return out.reshape(F, P, -1, 3)


def match_targets(body_model, frames: Sequence[MultiViewFrame], poses: PoseTensors, gate: float = 0.1
                  ) -> KeypointTargets | None:
    """Each view's detections matched to the people posed as `poses` (None without keypoints).

    gate: the largest mean pixel distance accepted, as a fraction of the image diagonal.
    """
    skeleton = _skeleton(frames)
    if skeleton is None:
        return None
    skinner = KeypointSkinner(body_model, skeleton)
    device = poses.body_pose.device
    names = sorted({c for frame in frames for c in frame.views})
    F, P = poses.body_pose.shape[:2]
    with torch.no_grad():
        X = keypoints3d(skinner, poses.detach())
    J = X.shape[2]
    uv = torch.zeros(len(names), F, P, J, 2, device=device)
    conf = torch.zeros(len(names), F, P, J, device=device)
    cams = []
    for c, name in enumerate(names):
        camera = next(frame.views[name].camera for frame in frames if name in frame.views)
        ct = camera_tensors(camera, device=device)
        cams.append(ct)
        limit = gate * float(np.hypot(camera.width, camera.height))
        for f, frame in enumerate(frames):
            view = frame.views.get(name)
            if view is None or not view.keypoints or view.keypoints[0].skeleton != skeleton:
                continue
            det = torch.as_tensor(view.keypoints_array(J), dtype=torch.float32, device=device)   # (D, J, 3)
            with torch.no_grad():
                proj = project_points(X[f], ct.K, ct.R, ct.t, ct.dist)                              # (P, J, 2)
            seen = (det[..., 2] > 0) & torch.isfinite(det[..., :2]).all(-1)
            dist = (proj[:, None] - torch.nan_to_num(det[None, ..., :2])).norm(dim=-1)             # (P, D, J)
            cost = (dist * seen[None]).sum(-1) / seen.sum(-1).clamp_min(1)[None]
            cost = torch.where(seen.sum(-1)[None] >= 3, cost, torch.full_like(cost, 1e9)).cpu().numpy()
            rows, cols = linear_sum_assignment(cost)
            for p, d in zip(rows, cols):
                if cost[p, d] < limit:
                    uv[c, f, p] = torch.nan_to_num(det[d, :, :2])
                    conf[c, f, p] = det[d, :, 2] * seen[d]
    if float(conf.sum()) == 0.0:
        return None
    focal = torch.tensor([0.5 * float(ct.K[..., 0, 0].mean() + ct.K[..., 1, 1].mean()) for ct in cams], device=device)
    return KeypointTargets(names, uv, conf, cams, focal, skinner)


def reprojection_term(targets: KeypointTargets, poses: PoseTensors, sigma: float = 0.05) -> torch.Tensor:
    """Confidence-weighted Geman-McClure of the reprojection residuals, in metres at the person."""
    X = keypoints3d(targets.skinner, poses)                    # (F, P, J, 3)
    total = X.new_zeros(())
    for c, ct in enumerate(targets.camera_tensors):
        proj = project_points(X, ct.K, ct.R, ct.t, ct.dist)
        depth = world_to_camera(X, ct.R, ct.t)[..., 2].detach().clamp_min(0.1)
        r2 = (((proj - targets.uv[c]) / targets.focal[c]) ** 2).sum(-1) * depth ** 2
        total = total + (targets.conf[c] * sigma ** 2 * r2 / (r2 + sigma ** 2)).sum()
    return total / targets.conf.sum().clamp_min(1e-6)
