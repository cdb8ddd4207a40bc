"""Whole-sequence (or window) reconstruction: run the tracker over frames and clean tracks in time."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from avatarpose_core.init.association import ViewGeometry
from avatarpose_core.init.completion import complete_track, joint_confidence
from avatarpose_core.init.skeletons import LIMB_CHAINS
from avatarpose_core.init.stitching import stitch_tracks
from avatarpose_core.init.temporal import constant_bone_lengths, fill_gaps, smooth, temporal_outliers
from avatarpose_core.init.tracking import MultiPersonTracker, PersonEstimate, TrackerConfig


@dataclass(frozen=True)
class TemporalConfig:
    """Offline clean-up: gaps up to `max_gap` frames are interpolated, then Gaussian smoothing, then (if
    the skeleton is known) each track's arm and leg bones get constant lengths and, with `complete`, the
    joints still unknown in a frame where the person is present are filled (`init.completion`)."""
    max_gap: int = 10
    outlier_radius: int = 2            # frames either side of the temporal median a joint is checked against
    outlier_threshold: float = 0.10     # metres from it that make a joint an outlier (0: no check)
    sigma: float = 1.0
    constant_bones: bool = True
    complete: bool = True


@dataclass
class TrackedSequence:
    """Tracks over F frames: `track_ids (T,)`, `joints (T, F, J, 3)` NaN where unknown,
    `present (T, F)` bool (the person exists in that frame), `confidence (T, F)`, and
    `joint_confidence (T, F, J)` (0 where unknown; before clean-up, the joints' summed inlier detection
    score in that frame, 0 where not triangulated)."""
    track_ids: np.ndarray
    joints: np.ndarray
    present: np.ndarray
    confidence: np.ndarray
    joint_confidence: np.ndarray | None = None

    def frame_people(self, f: int) -> tuple[np.ndarray, np.ndarray]:
        """(track ids (P,), joints (P, J, 3)) of the people present in frame f."""
        k = np.nonzero(self.present[:, f])[0]
        return self.track_ids[k], self.joints[k, f]


def collect_tracks(estimates: list[list[PersonEstimate]], num_joints: int,
                   keep: set[int] | None = None) -> TrackedSequence:
    """Stack per-frame estimates into per-track arrays (tracks ordered by id), only the ids in `keep` if
    given (the tracker's `confirmed_ids`: tentative tracks that never became people are left out)."""
    ids = sorted({e.track_id for frame in estimates for e in frame if keep is None or e.track_id in keep})
    row = {t: k for k, t in enumerate(ids)}
    F = len(estimates)
    joints = np.full((len(ids), F, num_joints, 3), np.nan)
    present = np.zeros((len(ids), F), dtype=bool)
    conf = np.zeros((len(ids), F))
    support = np.zeros((len(ids), F, num_joints))
    for f, frame in enumerate(estimates):
        for e in frame:
            if e.track_id not in row:
                continue
            joints[row[e.track_id], f] = e.joints
            present[row[e.track_id], f] = True
            conf[row[e.track_id], f] = e.confidence
            support[row[e.track_id], f] = e.support
    return TrackedSequence(np.array(ids, dtype=np.int64), joints, present, conf, support)


def clean_tracks(seq: TrackedSequence, config: TemporalConfig = TemporalConfig(), skeleton: str | None = None,
                 bone_lengths: dict[int, np.ndarray] | None = None) -> TrackedSequence:
    """Fill short gaps (the person becomes present there), smooth each track over time, fix bone lengths,
    fill the joints left unknown (`config.complete`, with a known skeleton) and rate every joint.

    Args:
        skeleton: the joints' skeleton ("body25", "coco17"); bones are only fixed when it is given.
        bone_lengths: track id -> known limb lengths (`LIMB_CHAINS` order); updated in place with the
            lengths of new tracks, so that a caller can keep them across windows.
    """
    raw = seq.joints.copy()
    if config.outlier_threshold > 0:
        for x in raw:
            x[temporal_outliers(x, config.outlier_radius, config.outlier_threshold)] = np.nan
    joints = np.stack([smooth(fill_gaps(x, config.max_gap), config.sigma) for x in raw]) \
        if len(raw) else raw
    if config.constant_bones and skeleton in LIMB_CHAINS:
        known = bone_lengths if bone_lengths is not None else {}
        for t, tid in enumerate(seq.track_ids):
            joints[t], used = constant_bone_lengths(joints[t], LIMB_CHAINS[skeleton], known.get(int(tid)))
            if np.isfinite(used).all():
                known[int(tid)] = used
    present = np.isfinite(joints).all(-1).any(-1) | seq.present
    conf = seq.confidence.copy()
    for t in range(len(conf)):        # filled frames get the mean confidence of the track's neighbours
        filled = present[t] & ~seq.present[t]
        if filled.any():
            conf[t, filled] = np.interp(np.nonzero(filled)[0], np.nonzero(seq.present[t])[0],
                                        seq.confidence[t, seq.present[t]])
    support = seq.joint_confidence if seq.joint_confidence is not None else np.zeros(joints.shape[:3])
    measured = np.isfinite(raw).all(-1) & np.isfinite(joints).all(-1)
    joint_conf = joint_confidence(joints, np.where(measured, support, 0.0))
    if config.complete and skeleton in LIMB_CHAINS:
        for t in range(len(joints)):
            joints[t], joint_conf[t] = complete_track(joints[t], joint_conf[t], present[t], skeleton)
    return TrackedSequence(seq.track_ids.copy(), joints, present, conf, joint_conf)


def reconstruct(geometry: ViewGeometry, frames: list[list[np.ndarray]], num_joints: int,
                tracker_config: TrackerConfig = TrackerConfig(),
                temporal: TemporalConfig | None = TemporalConfig(), skeleton: str | None = None) -> TrackedSequence:
    """Track people through `frames` (per frame, per view (P_v, J, 3) undistorted (u, v, score)).

    Returns the tracks, cleaned in time unless `temporal` is None.
    Only confirmed tracks are kept, and their fragments are stitched over the whole sequence (`stitching`).
    """
    tracker = MultiPersonTracker(geometry, num_joints, tracker_config)
    estimates = [tracker.step(f, views) for f, views in enumerate(frames)]
    seq = stitch_tracks(collect_tracks(estimates, num_joints, tracker.confirmed_ids), tracker_config.identity)
    return clean_tracks(seq, temporal, skeleton) if temporal is not None else seq
