"""How the refiner's output compares with a bag's /groundtruth/people (through avatarpose_core.metrics).

Ground truth and the fitted output people both carry the body model's 24 SMPL joints, so they compare
directly; output in another joint set (e.g. triangulated BODY25 joints, without the SMPL fit) is not
scored.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from avatarpose_core.metrics import match_people
from avatarpose_core.people import PeopleFrame

MATCH_THRESHOLD_M = 0.5  # a prediction further than this (MPJPE) from every GT person does not find it


@dataclass(frozen=True)
class GroundTruthScore:
    """MPJPE (metres) over the matched people of the compared frames, and how many GT people were found."""

    mpjpe_m: float
    frames: int
    gt_people: int
    found: int
    frames_all_found: int
    compared_on: str  # the joint set compared, e.g. "smpl24"

    @property
    def all_found(self) -> bool:
        return self.found == self.gt_people


def comparable_joints(frame: PeopleFrame, gt: PeopleFrame) -> np.ndarray | None:
    """The people of `frame` as (P, J, 3), or None when their joint set is not the ground truth's."""
    gt_set = gt.people[0].joint_set if gt.people else None
    if not frame.people:
        return np.zeros((0, gt.joints_array().shape[1] if gt.people else 24, 3))
    if gt_set is None or all(p.joint_set == gt_set for p in frame.people):
        return frame.joints_array()
    return None


def score_against_ground_truth(results: list[PeopleFrame], truth: dict[int, PeopleFrame],
                               slop_ns: int) -> GroundTruthScore | None:
    """Match every result frame to the ground-truth frame nearest in stamp (within `slop_ns`), people
    one-to-one by MPJPE (Hungarian, core metrics). None when no frame has comparable ground truth."""
    if not truth or not results:
        return None
    stamps = np.array(sorted(truth))
    errors, gt_people, found, compared, all_found, how = [], 0, 0, 0, 0, ""
    for frame in results:
        k = int(np.argmin(np.abs(stamps - frame.stamp_ns)))
        if abs(int(stamps[k]) - frame.stamp_ns) > slop_ns:
            continue
        gt = truth[int(stamps[k])]
        pred = comparable_joints(frame, gt)
        if pred is None:
            return None
        how = next((p.joint_set for p in gt.people), how)
        gt_joints = gt.joints_array() if gt.people else np.zeros((0,) + pred.shape[1:])
        _, _, mpjpe = match_people(pred, gt_joints, threshold=MATCH_THRESHOLD_M)
        errors.extend(mpjpe.tolist())
        compared += 1
        gt_people += len(gt.people)
        found += len(mpjpe)
        all_found += int(len(mpjpe) == len(gt.people))
    if not compared:
        return None
    return GroundTruthScore(float(np.mean(errors)) if errors else float("nan"), compared, gt_people, found,
                            all_found, how)


def mean_shared_volume(results: list[PeopleFrame], body_model) -> float | None:
    """Mean volume (cm^3) shared by different people's meshes per frame (core metric), or None when the
    people carry no SMPL parameters (the `joints` preset)."""
    people = [p for frame in results for p in frame.people]
    if not people or not any(np.any(p.body_pose) or np.any(p.betas) for p in people):
        return None
    from avatarpose_core.metrics import people_shared_volume

    return people_shared_volume(body_model, results)
