"""SMPL fit to tracked 3D joints over a window of frames, batched over people and frames (torch).

Stages (EasyMocap-style, as the AvatarPose release does): (1) betas from limb lengths, (2) per-frame root
rotation and translation, initialised in closed form (Kabsch on the torso) and refined, (3) all poses of
the window jointly, with a pose regulariser, stronger zero-pose pull on spine/feet/hands, SMPLify's elbow/
knee bending prior and temporal smoothness. LBFGS with strong-Wolfe line search throughout. Joints may be
missing (NaN or weight 0); a frame where a person is absent only feels the smoothness terms.
"""
from __future__ import annotations

import logging
import warnings
from dataclasses import dataclass

import numpy as np
import torch
from scipy.spatial.transform import Rotation

from avatarpose_core.body import get_joint_set
from avatarpose_core.init.errors import InitError
from avatarpose_core.init.keypoint_skinning import KeypointSkinner

log = logging.getLogger(__name__)

#: SMPLify bending prior: 72-d pose indices (elbows about y, knees about x) and the sign of "wrong" bending.
ANGLE_PRIOR_INDEX = (55, 58, 12, 15)
ANGLE_PRIOR_SIGN = (1.0, -1.0, -1.0, -1.0)
#: SMPL joints kept near zero rotation (spine1-3, feet, hands): 72-d rotation blocks.
ZERO_POSE_JOINTS = (3, 6, 9, 10, 11, 22, 23)
#: Torso keypoints (by name) used for the closed-form root initialisation.
TORSO = {"body25": ("Neck", "RShoulder", "LShoulder", "MidHip", "RHip", "LHip"),
         "coco17": ("left_shoulder", "right_shoulder", "left_hip", "right_hip"),
         "skel19": ("Neck", "RShoulder", "LShoulder", "MidHip", "RHip", "LHip")}


@dataclass(frozen=True)
class SMPLFitConfig:
    """Iterations per stage and loss weights (joint errors in metres; weights from the release, rescaled)."""
    shape_iterations: int = 40
    global_iterations: int = 20
    pose_iterations: int = 60
    w_joints: float = 1.0
    w_shape: float = 5e-3 * 1e-2      # betas regulariser relative to squared limb-length errors (m^2)
    w_pose: float = 1e-4 * 1e-2
    w_zero_pose: float = 1e-2 * 1e-2
    w_angle_prior: float = 1e-2 * 1e-2
    w_smooth: float = 1.0             # squared joint velocity differences (acceleration)
    w_pose_smooth: float = 1e-2 * 1e-2
    fit_shape: bool = True


@dataclass
class SMPLFit:
    """Fitted parameters for P people over F frames (numpy float64) and the fit's joints/errors."""
    betas: np.ndarray          # (P, 10)
    global_orient: np.ndarray  # (P, F, 3)
    body_pose: np.ndarray      # (P, F, 69)
    transl: np.ndarray         # (P, F, 3)
    joints: np.ndarray         # (P, F, J, 3) model keypoints in the fitted joint set
    error: np.ndarray          # (P, F) weighted mean joint error (m), NaN where the person had no joints


def _lbfgs(params: list[torch.Tensor], closure_loss, iterations: int) -> float:
    if iterations <= 0:
        return float("nan")
    opt = torch.optim.LBFGS(params, lr=1.0, max_iter=iterations, max_eval=3 * iterations,
                            line_search_fn="strong_wolfe",
                            tolerance_grad=1e-9, tolerance_change=1e-12, history_size=20)

    def closure():
        opt.zero_grad()
        loss = closure_loss()
        loss.backward()
        return loss
    return float(opt.step(closure).detach())


def kabsch(src: np.ndarray, dst: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Weighted rigid fit dst ~ R src + t for batches: src, dst (B, N, 3), w (B, N) -> R (B, 3, 3), t (B, 3).

    Batches with fewer than three weighted points get the identity rotation and the centroid shift.
    """
    wsum = np.maximum(w.sum(-1, keepdims=True), 1e-12)
    cs = (w[..., None] * src).sum(1) / wsum
    cd = (w[..., None] * dst).sum(1) / wsum
    H = np.einsum("bn,bni,bnj->bij", w, src - cs[:, None], dst - cd[:, None])
    U, _, Vt = np.linalg.svd(H)
    d = np.sign(np.linalg.det(Vt.transpose(0, 2, 1) @ U.transpose(0, 2, 1)))
    D = np.zeros_like(H)
    D[:, 0, 0] = D[:, 1, 1] = 1.0
    D[:, 2, 2] = np.where(d == 0, 1.0, d)
    R = Vt.transpose(0, 2, 1) @ D @ U.transpose(0, 2, 1)
    R = np.where(((w > 0).sum(-1) >= 3)[:, None, None], R, np.eye(3))
    return R, cd - np.einsum("bij,bj->bi", R, cs)


def _limb_lengths(X: torch.Tensor, bones: torch.Tensor) -> torch.Tensor:
    return (X[..., bones[:, 0], :] - X[..., bones[:, 1], :]).norm(dim=-1)


def fit_smpl_to_joints(model, joints: np.ndarray, weights: np.ndarray, joint_set: str,
                       config: SMPLFitConfig = SMPLFitConfig(), betas: np.ndarray | None = None,
                       init: SMPLFit | None = None) -> SMPLFit:
    """Fit SMPL to 3D joints of P people over F frames.

    Args:
        model: a `BodyModel` (its device and dtype are used).
        joints: (P, F, J, 3) world metres in `joint_set` order, NaN where missing.
        weights: (P, F, J) confidences (0 = ignore).
        betas: (P, 10) known shapes (kept fixed unless `config.fit_shape`); None starts from zero.
        init: a previous fit of the same shapes to start the poses from (e.g. the previous window).
    Returns:
        SMPLFit.
    """
    js = get_joint_set(joint_set)
    X_np = np.asarray(joints, dtype=np.float64)
    if X_np.ndim != 4 or X_np.shape[2:] != (len(js), 3):
        raise InitError(f"SMPL fit: joints must have shape (P, F, {len(js)}, 3) for {joint_set}, got {X_np.shape}")
    P, F, J, _ = X_np.shape
    W_np = np.where(np.isfinite(X_np).all(-1), np.asarray(weights, dtype=np.float64), 0.0)
    device, dtype = model.v_template.device, model.v_template.dtype
    tt = dict(device=device, dtype=dtype)
    X = torch.as_tensor(np.nan_to_num(X_np), **tt)
    W = torch.as_tensor(W_np, **tt)
    bones = torch.as_tensor(np.array(js.bones, dtype=np.int64), device=device)
    B = P * F

    skinner = KeypointSkinner(model, joint_set)

    def keypoints(b, go, bp, tr):
        return skinner(b.repeat_interleave(F, 0), go.reshape(B, 3), bp.reshape(B, 69),
                       tr.reshape(B, 3)).reshape(P, F, J, 3)

    # 1. shape from limb lengths (robust median over frames where both ends are seen)
    b = torch.zeros(P, 10, **tt) if betas is None else torch.as_tensor(betas, **tt).clone()
    a, c = np.array(js.bones).T
    lengths = np.linalg.norm(X_np[:, :, a] - X_np[:, :, c], axis=-1)              # (P, F, L)
    seen = (W_np[:, :, a] > 0) & (W_np[:, :, c] > 0)
    with warnings.catch_warnings():                                              # limbs never seen -> NaN
        warnings.simplefilter("ignore", RuntimeWarning)
        target = np.nanmedian(np.where(seen, lengths, np.nan), axis=1)            # (P, L)
    target_w = torch.as_tensor(np.isfinite(target).astype(np.float64), **tt)
    target_t = torch.as_tensor(np.nan_to_num(target), **tt)
    zeros_go, zeros_bp = torch.zeros(P, 3, **tt), torch.zeros(P, 69, **tt)
    if config.fit_shape and config.shape_iterations > 0 and target_w.sum() > 0:
        b.requires_grad_(True)

        def shape_loss():
            L = _limb_lengths(skinner(b, zeros_go, zeros_bp, torch.zeros(P, 3, **tt)), bones)
            return (target_w * (L - target_t) ** 2).sum() / target_w.sum().clamp_min(1) \
                + config.w_shape * (b ** 2).sum() / P
        _lbfgs([b], shape_loss, config.shape_iterations)
        b = b.detach()

    # 2. root rotation and translation: Kabsch on the torso, then refinement on all joints
    if init is not None:
        go = torch.as_tensor(init.global_orient, **tt).clone()
        bp = torch.as_tensor(init.body_pose, **tt).clone()
        tr = torch.as_tensor(init.transl, **tt).clone()
    else:
        with torch.no_grad():
            rest_kp = skinner(b, zeros_go, zeros_bp, torch.zeros(P, 3, **tt)).cpu().double().numpy()
            rest_root = model.rest_joints(b)[:, 0].cpu().double().numpy()
        torso = [js.index(n) for n in TORSO.get(joint_set, js.names[:0])] or list(range(J))
        src = np.repeat(rest_kp[:, None, torso], F, 1).reshape(B, len(torso), 3)
        R, t = kabsch(src, np.nan_to_num(X_np[:, :, torso]).reshape(B, len(torso), 3),
                      W_np[:, :, torso].reshape(B, len(torso)))
        # a frame without torso keeps the nearest frame's root (people absent or half seen)
        ok = (W_np[:, :, torso] > 0).sum(-1).reshape(B) >= 3
        if ok.any():
            idx = np.arange(B)
            good = idx[ok]
            nearest = good[np.abs(idx[:, None] - good[None]).argmin(1)]
            R, t = R[nearest], t[nearest]
        root = rest_root.repeat(F, 0)                                            # SMPL rotates about the root
        go = torch.as_tensor(Rotation.from_matrix(R).as_rotvec().reshape(P, F, 3), **tt)
        tr = torch.as_tensor((np.einsum("bij,bj->bi", R, root) + t - root).reshape(P, F, 3), **tt)
        bp = torch.zeros(P, F, 69, **tt)

    def data_term(kp):
        return (W * ((kp - X) ** 2).sum(-1)).sum() / W.sum().clamp_min(1e-6)

    if config.global_iterations > 0 and W.sum() > 0:
        go.requires_grad_(True)
        tr.requires_grad_(True)
        _lbfgs([go, tr], lambda: data_term(keypoints(b, go, bp, tr)), config.global_iterations)

    # 3. all poses of the window jointly
    go, tr = go.detach().requires_grad_(True), tr.detach().requires_grad_(True)
    bp = bp.detach().requires_grad_(True)
    sign = torch.tensor(ANGLE_PRIOR_SIGN, **tt)
    zero_idx = torch.tensor([3 * (j - 1) + k for j in ZERO_POSE_JOINTS for k in range(3)], device=device)
    bend_idx = torch.tensor([i - 3 for i in ANGLE_PRIOR_INDEX], device=device)

    def pose_loss(temporal: bool):
        kp = keypoints(b, go, bp, tr)
        loss = config.w_joints * data_term(kp)
        loss = loss + config.w_pose * (bp ** 2).sum() / B
        loss = loss + config.w_zero_pose * (bp[..., zero_idx] ** 2).sum() / B
        loss = loss + config.w_angle_prior * (torch.exp(bp[..., bend_idx] * sign) ** 2).sum() / B
        if temporal and F >= 3:
            acc = kp[:, 2:] - 2 * kp[:, 1:-1] + kp[:, :-2]
            loss = loss + config.w_smooth * (acc ** 2).sum(-1).mean()
        if temporal and F >= 2:
            pose = torch.cat([go, bp], -1)
            loss = loss + config.w_pose_smooth * ((pose[:, 1:] - pose[:, :-1]) ** 2).sum() / B
        return loss
    if config.pose_iterations > 0 and W.sum() > 0:
        # frames independently first (fast, well conditioned), then the window with its temporal terms
        _lbfgs([go, bp, tr], lambda: pose_loss(False), config.pose_iterations)
        _lbfgs([go, bp, tr], lambda: pose_loss(True), config.pose_iterations // 2)
    with torch.no_grad():
        kp = keypoints(b, go, bp, tr)
        err = (kp - X).norm(dim=-1)
        werr = (W * err).sum(-1) / W.sum(-1).clamp_min(1e-12)
        werr = torch.where(W.sum(-1) > 0, werr, torch.full_like(werr, float("nan")))
    as_np = lambda t: t.detach().cpu().double().numpy()  # noqa: E731
    return SMPLFit(as_np(b), as_np(go), as_np(bp), as_np(tr), as_np(kp), as_np(werr))
