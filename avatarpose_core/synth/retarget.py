"""Two-person BVH motion capture -> `Motion` on the body model, in the contract's world frame.

Pipeline per take: parse and forward-kinematics each BVH (drop the converter's T-pose frame); sample
each person's betas (seeded); transfer rotations (`pose_transfer`); resample to the capture rate
(slerp); place each person's hip midpoint on the BVH's, scaled by the body/BVH size ratio (vertical
per person, horizontal by one ratio shared by the pair so the relative placement in the shared lab
frame stays real); pick the window (default: centred on the closest contact); refine joint positions
(`motion_refine`); put feet on the floor; push people apart where they interpenetrate (`contact`).
The measured figures land in `Motion.info`.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from scipy.spatial.transform import Rotation

from .bvh import BVHMotion, forward_kinematics, read_bvh, rest_positions
from .contact import separate_people
from .motion_refine import ContactPairs, RefineConfig, posed_joints, refine_poses
from .motion_types import Motion, MotionError, PersonMotion, lerp
from .pose_transfer import (BVH_TO_WORLD, CMU_HIPS, CMU_SOURCES, CMU_TARGET_BONES, TARGET_JOINTS, local_rotations,
                            normalised_targets, transfer_global_rotations)

log = logging.getLogger(__name__)

CMU_UNIT_M = 0.0254 / 0.45  # 1 BVH unit of the CMU conversion in metres
HAND_JOINTS = (20, 21, 22, 23)


@dataclass(frozen=True)
class RetargetConfig:
    """How BVH takes become SMPL motion."""

    unit_m: float = CMU_UNIT_M
    drop_first_frame: bool = True  # the CMU conversion's T-pose
    betas_std: float = 1.0
    betas_clip: float = 2.0
    hand_extension_m: float = 0.095  # the CMU conversion dropped the wrist segment: hands end short
    # where the capture's people touch (a hand within these distances of the other), the refinement
    # keeps their offset (RefineConfig.contact_weight): hands meet, at some cost in joint error
    contact_full_m: float = 0.15  # joints of two people closer than this in the capture touch ...
    contact_none_m: float = 0.30  # ... and keep their offset with a weight fading to 0 at this distance
    penetration_tolerance_m: float = 0.015
    refine: RefineConfig = RefineConfig()


def _as_world(rotations: np.ndarray) -> np.ndarray:
    return np.einsum("ab,...bc->...ac", BVH_TO_WORLD, rotations)


def _joint_error_mm(joints: np.ndarray, targets: np.ndarray) -> float:
    """Mean distance (mm) over the finite targets; joints/targets (..., 24, 3)."""
    err = np.linalg.norm(joints - targets, axis=-1)
    return float(np.nanmean(err) * 1000.0)


class _Person:
    """One BVH person prepared for transfer: joints, scale, rest skeletons."""

    def __init__(self, bvh: BVHMotion, rest_joints: np.ndarray, unit_m: float):
        self.bvh = bvh
        self.names = bvh.skeleton.names
        needed = {s.bvh for s in CMU_SOURCES} | {t for s in CMU_SOURCES for _, t in s.children}
        missing = sorted(needed - set(self.names))
        if missing:
            raise MotionError(f"{bvh.path}: no joint(s) {', '.join(missing)}: retargeting expects the CMU "
                              "skeleton naming (Hips, LeftUpLeg, ..., as in B. Hahne's conversion)")
        self.rotations, positions = forward_kinematics(bvh)
        self.positions = positions * unit_m  # metres, BVH axes (Y up)
        self.bvh_rest = rest_positions(bvh.skeleton) * unit_m
        self.smpl_rest = rest_joints
        self.scale = _smpl_size(rest_joints) / _bvh_size(self.bvh_rest, self.names)


def _smpl_size(joints: np.ndarray) -> float:
    """Height proxy (m) of SMPL joints (24, 3): mean leg (hip-knee-ankle) plus hip midpoint to neck."""
    legs = sum(np.linalg.norm(joints[c] - joints[p]) for p, c in ((1, 4), (4, 7), (2, 5), (5, 8)))
    return float(legs / 2 + np.linalg.norm(joints[12] - 0.5 * (joints[1] + joints[2])))


def _bvh_size(positions: np.ndarray, names: tuple[str, ...]) -> float:
    """The same height proxy for BVH joint positions (J, 3), through the CMU target bones."""
    by_smpl = {b.smpl: positions[names.index(b.bvh)] for b in CMU_TARGET_BONES}
    return _smpl_size(np.stack([by_smpl.get(j, np.zeros(3)) for j in range(24)]))


def read_take(paths: list[Path], config: RetargetConfig) -> list[BVHMotion]:
    """Read the BVH files of one take and check they are frame-synchronous."""
    if not paths:
        raise MotionError("load_bvh_motion needs at least one BVH file")
    takes = [read_bvh(p) for p in paths]
    if config.drop_first_frame:
        takes = [t.drop_first_frames(1) for t in takes]
    for take in takes[1:]:
        if take.num_frames != takes[0].num_frames or abs(take.frame_time - takes[0].frame_time) > 1e-6:
            raise MotionError(f"{take.path}: {take.num_frames} frames at {take.fps:.3f} fps, but "
                              f"{takes[0].path} has {takes[0].num_frames} at {takes[0].fps:.3f}: not one take")
        if take.num_frames < 2:
            raise MotionError(f"{take.path}: needs at least 2 frames")
    return takes


def _capture_fps(frame_time: float) -> float:
    fps = 1.0 / frame_time
    return float(round(fps)) if abs(fps - round(fps)) < 1e-2 else fps


def sample_betas(count: int, seed: int, config: RetargetConfig) -> np.ndarray:
    """Betas (count, 10) drawn from the body model's N(0, 1) shape space, clipped to stay plausible."""
    rng = np.random.default_rng(seed)
    return np.clip(rng.normal(0.0, config.betas_std, (count, 10)), -config.betas_clip, config.betas_clip)


def _contact_pairs(raw: np.ndarray, config: RetargetConfig) -> ContactPairs:
    """Inter-person joint pairs near each other in the (scaled) capture; raw (P, T, 24, 3), NaN = none.

    Their offsets are kept by the refinement (weight 1 under `contact_full_m`, fading to 0 at
    `contact_none_m`), so where the capture's people touch, the bodies touch too.
    """
    rows = []
    joints = np.array(TARGET_JOINTS)
    span = config.contact_none_m - config.contact_full_m
    for a in range(raw.shape[0]):
        for b in range(a + 1, raw.shape[0]):
            d = np.linalg.norm(raw[a][:, joints, None] - raw[b][:, None, joints], axis=-1)  # (T, J, J)
            weight = np.clip((config.contact_none_m - d) / span, 0.0, 1.0)
            # contacts made by a hand, each with the other's nearest joint only (over-constraining an
            # arm to several joints of the other body would bend it away from the capture)
            hand = np.isin(joints, HAND_JOINTS)
            T = d.shape[0]
            keep = np.zeros_like(weight, dtype=bool)
            frames = np.arange(T)[:, None]
            for i in np.flatnonzero(hand):
                keep[frames, i, np.argmin(d[:, i, :], axis=1)[:, None]] = True
                keep[frames, np.argmin(d[:, :, i], axis=1)[:, None], i] = True
            weight = np.where(keep, weight, 0.0)
            for ia, ib in zip(*np.nonzero(weight.any(0))):
                rows.append((a, joints[ia], b, joints[ib], weight[:, ia, ib],
                             raw[a][:, joints[ia]] - raw[b][:, joints[ib]]))
    if not rows:
        empty = np.zeros(0, dtype=np.int64)
        T = raw.shape[1]
        return ContactPairs(empty, empty, empty, empty, np.zeros((0, T)), np.zeros((0, T, 3)))
    cols = list(zip(*rows))
    return ContactPairs(*(np.array(c) for c in cols[:4]), np.stack(cols[4]), np.stack(cols[5]))


def closest_contact_time(motion: Motion, body_model=None) -> float:
    """Time (s) of the frame where two people come closest: the min distance from either one's hand
    joints (wrists, hands) to any joint of the other."""
    if len(motion.people) < 2:
        raise MotionError(f"motion {motion.name!r}: closest contact needs two people")
    return closest_frame(motion_joints(motion, body_model)) / motion.fps


def closest_frame(joints: np.ndarray) -> int:
    """Frame where one person's hand joints come closest to any joint of another; joints (P, T, 24, 3),
    NaN for joints to ignore."""
    hands = list(HAND_JOINTS)
    best = np.full(joints.shape[1], np.inf)
    for a in range(joints.shape[0]):
        for b in range(joints.shape[0]):
            if a != b:
                d = np.linalg.norm(joints[a][:, hands, None] - joints[b][:, None], axis=-1)
                best = np.minimum(best, np.nanmin(np.where(np.isnan(d), np.inf, d), axis=(1, 2)))
    return int(np.argmin(best))


def motion_joints(motion: Motion, body_model=None) -> np.ndarray:
    """SMPL joints (P, T, 24, 3) of every person of a motion (the body model's kinematics, no skinning)."""
    model = resolve_body_model(body_model)
    with torch.no_grad():
        rest = model.rest_joints(model_tensor(model, np.stack([p.betas for p in motion.people])))
        joints = posed_joints(rest, model.parents, model_tensor(model, np.stack([p.poses for p in motion.people])),
                              model_tensor(model, np.stack([p.transl for p in motion.people])))
    return joints.double().cpu().numpy()


def motion_vertices(motion: Motion, body_model=None) -> np.ndarray:
    """Posed vertices (P, T, V, 3) of every person."""
    model = resolve_body_model(body_model)
    out = []
    with torch.no_grad():
        for person in motion.people:
            f = lambda x: model_tensor(model, x)  # noqa: E731
            res = model(f(person.betas[None]), f(person.global_orient), f(person.body_pose), f(person.transl))
            out.append(res.vertices.double().cpu().numpy())
    return np.stack(out)


def model_tensor(model, x) -> torch.Tensor:
    """float32 tensor of `x` on the body model's device (the CUDA path when the model is there)."""
    return torch.as_tensor(np.asarray(x), dtype=torch.float32, device=model.v_template.device)


def resolve_body_model(body_model):
    """The given body model, or the bundled open one."""
    if body_model is None:
        from ..body import load_body_model
        body_model = load_body_model()
    return body_model


def load_bvh_motion(paths: list[Path], *, fps: float = 30.0, frames: int = 16, start: float | None = None,
                    seed: int = 0, body_model=None, config: RetargetConfig = RetargetConfig()) -> Motion:
    """Retarget a take (one BVH per person, one shared lab frame) onto the body model.

    Args:
        paths: the BVH files of one take, one per person.
        fps: the capture rate to resample to; frames: window length.
        start: window start in seconds; None centres the window on the closest contact in the
            capture (a hand of one person nearest any joint of another; a single person starts at 0).
        seed: draws each person's betas.
    Returns:
        Motion with `info`: retarget_error_mm (mean joint error vs the bone-length-normalised BVH
        after refinement; retarget_error_mm_transfer before it), contact_time_s, start_s, floor and
        interpenetration figures (metres, before/after separation).
    Raises:
        BVHError for unreadable files, MotionError for a take that does not fit the request.
    """
    model = resolve_body_model(body_model)
    paths = [Path(p) for p in paths]
    takes = read_take(paths, config)
    capture_fps = _capture_fps(takes[0].frame_time)
    betas = sample_betas(len(takes), seed, config)
    with torch.no_grad():
        rest = model.rest_joints(model_tensor(model, betas)).double().cpu().numpy()
    parents = model.parents.cpu().numpy()
    people = [_Person(t, rest[i], config.unit_m) for i, t in enumerate(takes)]
    pair_scale = float(np.mean([p.scale for p in people]))

    # rotation transfer at the capture rate, then resampling to the requested rate
    src_t = np.arange(takes[0].num_frames) / capture_fps
    motions = []
    for person, b in zip(people, betas):
        glob = transfer_global_rotations(person.rotations, person.positions, person.bvh_rest,
                                         person.names, person.smpl_rest)
        local = local_rotations(glob, parents)
        local[:, 0] = _as_world(glob[:, 0])
        rotvec = Rotation.from_matrix(local.reshape(-1, 3, 3)).as_rotvec().reshape(len(src_t), 24, 3)
        motions.append(PersonMotion(b, rotvec[:, 0], rotvec[:, 1:].reshape(-1, 69), np.zeros((len(src_t), 3))))
    name = "+".join(p.stem for p in paths)
    full = Motion(motions, capture_fps, name, " ".join(str(p) for p in paths)).resample(fps)
    dst_t = np.arange(full.num_frames) / fps

    # placement: the hip midpoint follows the scaled BVH hip midpoint
    targets, raw = [], []
    for person in people:
        idx = [person.names.index(h) for h in CMU_HIPS]
        mid = lerp(0.5 * (person.positions[:, idx[0]] + person.positions[:, idx[1]]), src_t, dst_t)
        centre = mid * np.array([pair_scale, person.scale, pair_scale])
        pos = lerp(person.positions, src_t, dst_t)
        tgt = normalised_targets(pos, person.names, person.smpl_rest, centre)
        targets.append(np.einsum("ab,tjb->tja", BVH_TO_WORLD, tgt))
        raw_joints = np.full_like(tgt, np.nan)
        for bone in CMU_TARGET_BONES:
            raw_joints[:, bone.smpl] = pos[:, person.names.index(bone.bvh)]
        for wrist, elbow in ((20, 18), (21, 19)):  # put back the wrist segment the conversion dropped
            forearm = raw_joints[:, wrist] - raw_joints[:, elbow]
            raw_joints[:, wrist] += config.hand_extension_m * forearm / np.linalg.norm(forearm, axis=-1,
                                                                                      keepdims=True)
        raw_joints *= pair_scale
        raw.append(np.einsum("ab,tjb->tja", BVH_TO_WORLD, raw_joints))
    targets, raw = np.stack(targets), np.stack(raw)
    joints0 = motion_joints(full, model)
    hip_mid = lambda j: 0.5 * (j[..., 1, :] + j[..., 2, :])  # noqa: E731
    transl = hip_mid(targets) - hip_mid(joints0)
    full = Motion([p.with_poses(p.poses, transl[i]) for i, p in enumerate(full.people)],
                  full.fps, full.name, full.source)

    # the window
    if frames > full.num_frames:
        raise MotionError(f"{name}: {frames} frames at {fps:g} fps do not fit in the {full.duration:.2f} s take")
    contact_t = closest_frame(raw) / fps if len(people) > 1 else 0.0  # in the capture itself
    if start is None:
        first = int(np.clip(round(contact_t * fps) - (frames - 1) // 2, 0, full.num_frames - frames))
    else:
        first = int(round(start * fps))
        if first < 0 or first + frames > full.num_frames:
            raise MotionError(f"{name}: start {start:.3f} s + {frames} frames at {fps:g} fps is outside "
                              f"the {full.duration:.2f} s take")
    win = slice(first, first + frames)
    motion, targets, raw = full[win], targets[:, win], raw[:, win]
    return _finish(motion, model, targets, raw, config, contact_t, first / fps)


def _finish(motion: Motion, model, targets: np.ndarray, raw: np.ndarray, config: RetargetConfig,
            contact_t: float, start: float) -> Motion:
    """Refine, put feet on the floor, separate, centre; record the figures."""
    parents = model.parents.cpu().numpy()
    betas = np.stack([p.betas for p in motion.people])
    with torch.no_grad():
        rest = model.rest_joints(model_tensor(model, betas)).double().cpu().numpy()
    poses = np.stack([p.poses for p in motion.people])
    transl = np.stack([p.transl for p in motion.people])
    before = _joint_error_mm(motion_joints(motion, model), targets)
    contacts = _contact_pairs(raw, config)
    poses, transl = refine_poses(rest, parents, poses, transl, targets, contacts, config.refine,
                                 device=model.v_template.device)
    motion = Motion([p.with_poses(poses[i], transl[i]) for i, p in enumerate(motion.people)],
                    motion.fps, motion.name, motion.source)
    after = _joint_error_mm(motion_joints(motion, model), targets)

    # feet on the floor: lowest vertex over the window at z = 0, per person
    verts = motion_vertices(motion, model)
    lift = -verts[..., 2].min(axis=(1, 2))  # (P,)
    transl = transl + np.stack([np.zeros_like(lift), np.zeros_like(lift), lift], -1)[:, None]
    verts[..., 2] += lift[:, None, None]
    # centre the group horizontally at the world origin (a rigid move: relative placement kept)
    centre = transl[..., :2].mean(axis=(0, 1))
    transl[..., :2] -= centre
    verts[..., :2] -= centre
    faces = model.faces.cpu().numpy()
    shifts, depth_before, depth_after = separate_people(verts, faces, config.penetration_tolerance_m)
    transl = transl + shifts
    verts = verts + shifts[:, :, None]
    motion = Motion([p.with_poses(p.poses, transl[i]) for i, p in enumerate(motion.people)],
                    motion.fps, motion.name, motion.source)
    floor = verts[..., 2].min(axis=2)  # (P, T) lowest vertex per frame
    info = {
        "retarget_error_mm_transfer": before,
        "retarget_error_mm": after,
        "contact_time_s": contact_t,
        "start_s": start,
        "floor_min_m": float(floor.min()),
        "floor_median_lowest_m": float(np.median(floor)),
        "penetration_max_m_before": float(depth_before.max()),
        "penetration_max_m": float(depth_after.max()),
    }
    log.info("%s: retarget error %.1f mm (transfer %.1f), max interpenetration %.1f mm (before %.1f)",
             motion.name, after, before, 1000 * depth_after.max(), 1000 * depth_before.max())
    return Motion(motion.people, motion.fps, motion.name, motion.source, info)
