"""How the refiner's output compares with a bag's /groundtruth/people (through avatarpose_core.metrics)."""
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

    @property
    def all_found(self) -> bool:
        return self.found == self.gt_people


def score_against_ground_truth(results: list[PeopleFrame], truth: dict[int, PeopleFrame],
                               slop_ns: int) -> GroundTruthScore | None:
    """Match every result frame to the ground-truth frame nearest in stamp (within `slop_ns`), people
    one-to-one by MPJPE (Hungarian, core metrics). None when no frame has ground truth or joint sets differ."""
    if not truth or not results:
        return None
    stamps = np.array(sorted(truth))
    errors, gt_people, found, compared, all_found = [], 0, 0, 0, 0
    for frame in results:
        k = int(np.argmin(np.abs(stamps - frame.stamp_ns)))
        if abs(int(stamps[k]) - frame.stamp_ns) > slop_ns:
            continue
        gt = truth[int(stamps[k])]
        if frame.people and gt.people and frame.people[0].joint_set != gt.people[0].joint_set:
            return None
        gt_joints = gt.joints_array()
        pred = frame.joints_array() if frame.people else np.zeros((0,) + gt_joints.shape[1:])
        _, _, mpjpe = match_people(pred, gt_joints, threshold=MATCH_THRESHOLD_M)
        errors.extend(mpjpe.tolist())
        compared += 1
        gt_people += len(gt.people)
        found += len(mpjpe)
        all_found += int(len(mpjpe) == len(gt.people))
    if not compared:
        return None
    return GroundTruthScore(float(np.mean(errors)) if errors else float("nan"), compared, gt_people, found, all_found)
