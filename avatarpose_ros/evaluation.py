"""How the refiner's output compares with a bag's /groundtruth/people (through avatarpose_core.metrics).

Ground truth carries the 24 SMPL joints. Output people are compared on the same 24 joints: those of
their SMPL parameters, posed by the body model they name (the joint sets the stages triangulate, such
as BODY25, are not in the ground truth). People without SMPL parameters are compared on their joints
when those are in the ground truth's joint set.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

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
    compared_on: str  # "smpl24 joints of the SMPL fit" or the joint set

    @property
    def all_found(self) -> bool:
        return self.found == self.gt_people


def smpl_joints(frame: PeopleFrame, body_model) -> np.ndarray:
    """(P, 24, 3) SMPL joints of every person's parameters posed by `body_model` (float64 numpy)."""
    if not frame.people:
        return np.zeros((0, 24, 3))
    device = body_model.v_template.device

    def stack(attr: str) -> torch.Tensor:
        return torch.as_tensor(np.stack([getattr(p, attr) for p in frame.people]), dtype=torch.float32, device=device)
    with torch.no_grad():
        out = body_model(stack("betas"), stack("global_orient"), stack("body_pose"), stack("transl"))
    return out.joints.double().cpu().numpy()


def comparable_joints(frame: PeopleFrame, gt: PeopleFrame, body_model) -> tuple[np.ndarray, str] | None:
    """The people of `frame` as (P, J, 3) in the ground truth's joint set, or None if they cannot be."""
    gt_set = gt.people[0].joint_set if gt.people else "smpl24"
    if not frame.people:
        return np.zeros((0, gt.joints_array().shape[1] if gt.people else 24, 3)), gt_set
    if all(p.joint_set == gt_set for p in frame.people):
        return frame.joints_array(), gt_set
    if gt_set == "smpl24" and body_model is not None and all(p.body_model == body_model.model_id for p in frame.people):
        return smpl_joints(frame, body_model), "smpl24 joints of the SMPL fit"
    return None


def score_against_ground_truth(results: list[PeopleFrame], truth: dict[int, PeopleFrame], slop_ns: int,
                               body_model=None) -> GroundTruthScore | None:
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
        pred = comparable_joints(frame, gt, body_model)
        if pred is None:
            return None
        pred, how = pred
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
