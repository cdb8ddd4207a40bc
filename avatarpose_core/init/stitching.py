"""Track identity without appearance: evidence that a track is a person, and fragments stitched across gaps.

Clutter (detections of nobody, or a person glimpsed by two views for a few frames) makes short tracks, and a
person lost for a moment comes back under a new id. Both cost the refinement an avatar, so:

- a track is *confirmed* only on evidence: seen in `min_frames` frames by at least `min_views` views each
  (capped at the number of cameras), with plausible limb lengths (`plausible_bones`);
- a fragment that starts after another ended is the same person when the earlier one, carried on at its
  last velocity, or the later one, carried back at its first, lands near the other's end (a radius that
  grows with the gap), and their limbs have the same lengths. The tracker (`tracking.py`) applies this
  online to tracks lost for up to `StitchConfig.online_frames`; `stitch_tracks` applies it offline to a whole
  recording, where `max_gap` frames may separate the fragments.

Positions are the mean of the torso joints (neck, shoulders, hips) that are known: the "root".
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from avatarpose_core.init.skeletons import LIMB_CHAINS

#: Torso joints averaged into a track's root position, per skeleton.
TORSO_JOINTS = {"body25": (1, 2, 5, 8, 9, 12), "coco17": (5, 6, 11, 12)}
SKELETON_OF_JOINTS = {25: "body25", 17: "coco17"}


@dataclass(frozen=True)
class StitchConfig:
    """Confirmation and stitching settings (metres, frames)."""
    min_frames: int = 5              # frames a track is seen in by min_views views before it is confirmed
    min_views: int = 3               # (capped at the number of cameras)
    bone_range: tuple[float, float] = (0.12, 0.65)   # plausible median length of every long limb
    bone_tolerance: float = 0.2      # relative difference of median limb lengths of two fragments
    radius: float = 0.35             # root distance that stitches two fragments across a short gap ...
    speed: float = 0.03              # ... plus this much per frame of gap (a person walking at ~1 m/s) ...
    max_radius: float = 1.2          # ... up to this
    velocity_frames: int = 8         # frames at a fragment's end that give its velocity
    max_velocity: float = 0.08       # per-frame velocity used for carrying a fragment on (clipped)
    online_frames: int = 60          # the tracker keeps a lost confirmed track this long to re-find it
    max_gap: int = 150               # offline: longest gap between fragments that are stitched
    max_overlap: int = 5             # offline: fragments may overlap this many frames ...
    overlap_distance: float = 0.3    # ... if their roots stay this close there (a duplicate)
    min_track_frames: int = 5        # offline: a track seen in fewer frames after stitching is dropped


def skeleton_of(num_joints: int) -> str | None:
    return SKELETON_OF_JOINTS.get(num_joints)


def roots(joints: np.ndarray) -> np.ndarray:
    """(..., 3) mean of the known torso joints of (..., J, 3) joints (all joints if the skeleton is unknown);
    NaN where none is known."""
    skeleton = skeleton_of(joints.shape[-2])
    torso = joints[..., list(TORSO_JOINTS[skeleton]), :] if skeleton else joints
    known = np.isfinite(torso).all(-1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(known, torso, 0.0).sum(-2) / known.sum(-2)


def bone_lengths(joints: np.ndarray) -> np.ndarray:
    """(..., L) lengths of the long limbs (`LIMB_CHAINS`) of (..., J, 3) joints; NaN where unknown."""
    skeleton = skeleton_of(joints.shape[-2])
    if skeleton is None:
        return np.zeros(joints.shape[:-2] + (0,))
    a, b = np.array(LIMB_CHAINS[skeleton]).T
    return np.linalg.norm(joints[..., b, :] - joints[..., a, :], axis=-1)


def median_bones(history: np.ndarray) -> np.ndarray:
    """(L,) median over frames of (F, L) limb lengths, NaN where a limb was never measured."""
    out = np.full(history.shape[-1], np.nan)
    for k in range(history.shape[-1]):
        seen = history[:, k][np.isfinite(history[:, k])]
        if len(seen):
            out[k] = np.median(seen)
    return out


def plausible_bones(lengths: np.ndarray, config: StitchConfig) -> bool:
    """True when every measured median limb length is in `config.bone_range` (and at least one is measured,
    unless the skeleton has no limbs we know)."""
    seen = lengths[np.isfinite(lengths)]
    if lengths.size and not seen.size:
        return False
    lo, hi = config.bone_range
    return bool(np.all((seen >= lo) & (seen <= hi)))


def bones_match(a: np.ndarray, b: np.ndarray, config: StitchConfig) -> bool:
    """True when the limbs both fragments measured have lengths within `bone_tolerance` (relative, median)."""
    both = np.isfinite(a) & np.isfinite(b)
    if not both.any():
        return True
    rel = np.abs(a[both] - b[both]) / np.maximum(0.5 * (a[both] + b[both]), 1e-6)
    return bool(np.median(rel) <= config.bone_tolerance)


def velocity(frames: np.ndarray, positions: np.ndarray, config: StitchConfig) -> np.ndarray:
    """(3,) per-frame velocity from positions (N, 3) at frames (N,) (least squares), clipped in norm."""
    ok = np.isfinite(positions).all(-1)
    f, x = frames[ok], positions[ok]
    if len(f) < 2 or f[-1] == f[0]:
        return np.zeros(3)
    fc = f - f.mean()
    v = (fc[:, None] * (x - x.mean(0))).sum(0) / (fc ** 2).sum()
    n = np.linalg.norm(v)
    return v if n <= config.max_velocity else v * (config.max_velocity / n)


def gap_distance(end_frame: int, end_root: np.ndarray, end_velocity: np.ndarray, start_frame: int,
                 start_root: np.ndarray, start_velocity: np.ndarray) -> float:
    """Distance between two fragments across their gap: the smaller of the earlier one carried forward to
    the later one's start and the later one carried back to the earlier one's end (constant velocity)."""
    gap = start_frame - end_frame
    forward = np.linalg.norm(end_root + end_velocity * gap - start_root)
    backward = np.linalg.norm(start_root - start_velocity * gap - end_root)
    d = min(forward, backward)
    return float(d) if np.isfinite(d) else float("inf")


def stitch_radius(gap: int, config: StitchConfig) -> float:
    """How far apart two fragments `gap` frames apart may be and still be one person."""
    return min(config.radius + config.speed * max(gap, 0), config.max_radius)


@dataclass
class _Fragment:
    """What `stitch_tracks` needs of one track: its frames, end roots and velocities, median limbs."""
    frames: np.ndarray
    roots: np.ndarray
    start_velocity: np.ndarray
    end_velocity: np.ndarray
    bones: np.ndarray

    @classmethod
    def of(cls, joints: np.ndarray, present: np.ndarray, config: StitchConfig) -> _Fragment:
        frames = np.nonzero(present & np.isfinite(joints).all(-1).any(-1))[0]
        r = roots(joints[frames])
        known = np.isfinite(r).all(-1)
        frames, r = frames[known], r[known]
        n = config.velocity_frames
        return cls(frames, r, velocity(frames[:n], r[:n], config), velocity(frames[-n:], r[-n:], config),
                   median_bones(bone_lengths(joints[frames])))


def _link_cost(a: _Fragment, b: _Fragment, config: StitchConfig) -> float:
    """Cost of `b` continuing `a` (inf when it cannot): root distance across the gap or over the overlap."""
    if len(a.frames) == 0 or len(b.frames) == 0 or b.frames[0] <= a.frames[0] or b.frames[-1] <= a.frames[-1]:
        return float("inf")
    gap = int(b.frames[0] - a.frames[-1])
    if gap > config.max_gap or gap < -config.max_overlap or not bones_match(a.bones, b.bones, config):
        return float("inf")
    if gap <= 0:                                  # overlapping: a duplicate when the roots stay together
        common, ia, ib = np.intersect1d(a.frames, b.frames, return_indices=True)
        if len(common) == 0:
            return float("inf")
        d = float(np.linalg.norm(a.roots[ia] - b.roots[ib], axis=-1).mean())
        return d if d < config.overlap_distance else float("inf")
    d = gap_distance(a.frames[-1], a.roots[-1], a.end_velocity, b.frames[0], b.roots[0], b.start_velocity)
    return d if d < stitch_radius(gap, config) else float("inf")


def stitch_tracks(seq, config: StitchConfig = StitchConfig()):
    """Offline, over a whole recording: join fragments of one person under the earliest fragment's id, then
    drop tracks seen in fewer than `min_track_frames` frames or with implausible limbs.

    Args:
        seq: a `sequence.TrackedSequence` (tracks ordered by id).
    Returns:
        a new TrackedSequence; where joined fragments overlap, each frame keeps the more confident one
        (its joints, confidence and per-joint support together).
    """
    T = len(seq.track_ids)
    frags = [_Fragment.of(seq.joints[t], seq.present[t], config) for t in range(T)]
    links = sorted((c, a, b) for a in range(T) for b in range(T) if a != b
                   for c in [_link_cost(frags[a], frags[b], config)] if np.isfinite(c))
    successor, predecessor = {}, {}
    head = list(range(T))                         # the first fragment of each track's chain

    def chain_head(t: int) -> int:
        while head[t] != t:
            t = head[t]
        return t
    for _, a, b in links:
        if a in successor or b in predecessor or chain_head(a) == chain_head(b):
            continue
        successor[a], predecessor[b] = b, a
        head[b] = a
    support = seq.joint_confidence if seq.joint_confidence is not None else np.zeros(seq.joints.shape[:3])
    keep_ids, joints, present, conf, joint_conf = [], [], [], [], []
    for t in range(T):
        if t in predecessor:
            continue
        X, P, C, S = seq.joints[t].copy(), seq.present[t].copy(), seq.confidence[t].copy(), support[t].copy()
        u = t
        while u in successor:
            u = successor[u]
            take = seq.present[u] & (~P | (seq.confidence[u] > C))
            X[take], P[take], C[take], S[take] = seq.joints[u][take], True, seq.confidence[u][take], support[u][take]
        measured = P & np.isfinite(X).all(-1).any(-1)
        if measured.sum() < config.min_track_frames or not plausible_bones(
                median_bones(bone_lengths(X[measured])), config):
            continue
        keep_ids.append(seq.track_ids[t])
        joints.append(X)
        present.append(P)
        conf.append(C)
        joint_conf.append(S)
    F, J = seq.joints.shape[1:3]
    return type(seq)(np.array(keep_ids, dtype=np.int64),
                     np.stack(joints) if joints else np.zeros((0, F, J, 3)),
                     np.stack(present) if present else np.zeros((0, F), dtype=bool),
                     np.stack(conf) if conf else np.zeros((0, F)),
                     np.stack(joint_conf) if joint_conf else np.zeros((0, F, J)))
