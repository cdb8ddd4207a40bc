"""Multi-person 3D pose metrics: MPJPE, PCP3D (Shelf protocol and per-limb), AP@K, recall, PCK.

Everything is in the units of the inputs (the defaults assume millimetres, as every published table does).
Joints that are NaN in the ground truth are absent and ignored. A NaN prediction of a present joint is left
out of MPJPE (matching and reported) but counts as wrong in PCP and PCK. Two matching rules exist because
the field uses two:

- `match_people`: one-to-one Hungarian matching on MPJPE (scipy `linear_sum_assignment`), a pair kept only
  under `threshold`. Used by `evaluate_frames` for MPJPE, per-limb PCP, PCK and the breakdowns.
- The Shelf/Campus protocol (`shelf_pcp`, VoxelPose/MVPose): each GT actor takes the prediction of lowest
  MPJPE, a prediction may serve several actors. Only use it to compare with the published Shelf tables.
- AP@K follows VoxelPose: every prediction is paired with its nearest GT, predictions are ranked by score
  and a GT is claimed by the first prediction under K.
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
from scipy.optimize import linear_sum_assignment

#: Shelf/Campus parts: 9 limbs over the Shelf-14 joints, then the torso (mid-hip -> Bottom-Head, joint 12).
SHELF_LIMBS: tuple[tuple[int, int], ...] = (
    (0, 1), (1, 2), (3, 4), (4, 5), (6, 7), (7, 8), (9, 10), (10, 11), (12, 13))
SHELF_PART_NAMES: tuple[str, ...] = (
    "R-lower-leg", "R-upper-leg", "L-upper-leg", "L-lower-leg", "R-forearm", "R-upper-arm",
    "L-upper-arm", "L-forearm", "head", "torso")
AP_THRESHOLDS: tuple[float, ...] = (25.0, 50.0, 100.0, 150.0)


class MetricsError(ValueError):
    """Inputs to a metric have inconsistent shapes or frames."""


def _check_people(x: np.ndarray, what: str) -> np.ndarray:
    x = np.asarray(x, dtype=np.float64)
    if x.ndim == 2:
        x = x[None]
    if x.ndim != 3 or x.shape[-1] != 3:
        raise MetricsError(f"{what} must have shape (N, J, 3), got {x.shape}")
    return x


def joint_errors(pred: np.ndarray, gt: np.ndarray) -> np.ndarray:
    """Per-joint Euclidean errors between every prediction and every GT person.

    Args:
        pred: (P, J, 3); gt: (G, J, 3), NaN for absent joints.
    Returns:
        (P, G, J): NaN where the GT joint is absent, +inf where only the prediction is missing.
    """
    d = np.linalg.norm(pred[:, None] - gt[None], axis=-1)
    gt_absent = ~np.isfinite(gt).all(-1)[None]
    return np.where(gt_absent, np.nan, np.where(np.isfinite(d), d, np.inf))


def mpjpe_matrix(pred: np.ndarray, gt: np.ndarray, min_predicted: float = 0.5) -> np.ndarray:
    """(P, G) mean per-joint error over the joints present in the GT and predicted.

    A prediction that gives fewer than `min_predicted` of a GT person's present joints is infinitely far
    from it (so incomplete skeletons still match, but a stray limb does not).
    """
    pred, gt = _check_people(pred, "pred"), _check_people(gt, "gt")
    if pred.shape[1] != gt.shape[1]:
        raise MetricsError(f"pred has {pred.shape[1]} joints, gt has {gt.shape[1]}")
    if len(pred) == 0 or len(gt) == 0:
        return np.zeros((len(pred), len(gt)))
    err = joint_errors(pred, gt)
    both = np.isfinite(err)
    n_both = both.sum(-1)
    n_gt = np.isfinite(gt).all(-1).sum(-1)[None]
    mean = np.where(both, err, 0.0).sum(-1) / np.maximum(n_both, 1)
    return np.where((n_both > 0) & (n_both >= min_predicted * n_gt), mean, np.inf)


def match_people(pred: np.ndarray, gt: np.ndarray, threshold: float = 500.0
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One-to-one Hungarian matching of predictions to GT people on MPJPE.

    Args:
        pred: (P, J, 3); gt: (G, J, 3); threshold: pairs at or above this MPJPE are dropped.
    Returns:
        pred_index (M,), gt_index (M,), mpjpe (M,) of the kept pairs, sorted by gt_index.
    """
    cost = mpjpe_matrix(pred, gt)
    empty = np.zeros(0, dtype=np.int64)
    if cost.size == 0:
        return empty, empty, np.zeros(0)
    big = 1e12
    rows, cols = linear_sum_assignment(np.where(np.isfinite(cost), cost, big))
    keep = cost[rows, cols] < threshold
    rows, cols = rows[keep], cols[keep]
    order = np.argsort(cols)
    return rows[order], cols[order], cost[rows, cols][order]


def limb_correct(pred: np.ndarray, gt: np.ndarray, bones: Sequence[tuple[int, int]], alpha: float = 0.5,
                 inclusive: bool = True) -> np.ndarray:
    """Per-limb PCP test for paired people: mean endpoint error vs `alpha` x GT limb length.

    Args:
        pred, gt: (N, J, 3) paired people; bones: (a, b) joint pairs.
        inclusive: `<=` (Shelf protocol) if True, `<` otherwise.
    Returns:
        (N, L) float: 1 correct, 0 wrong, NaN where a GT endpoint is absent.
    """
    a, b = np.array(bones, dtype=np.int64).T
    e = np.linalg.norm(pred - gt, axis=-1)
    e = np.where(np.isfinite(e), e, np.inf)
    mean_err = 0.5 * (e[:, a] + e[:, b])
    length = np.linalg.norm(gt[:, a] - gt[:, b], axis=-1)
    ok = mean_err <= alpha * length if inclusive else mean_err < alpha * length
    return np.where(np.isfinite(length), ok.astype(np.float64), np.nan)


# --------------------------------------------------------------------------------------------------
# Shelf / Campus protocol
@dataclass
class ShelfPCP:
    """Shelf PCP3D. `per_actor` (A,) in %, `per_part` (A, 10) in %, `average` over `evaluated` actors."""
    per_actor: np.ndarray
    per_part: np.ndarray
    average: float
    recall: float
    mpjpe: float
    evaluated: tuple[int, ...]

    def as_dict(self) -> dict:
        return {"pcp_per_actor": [round(float(v), 2) for v in self.per_actor[list(self.evaluated)]],
                "pcp_average": round(self.average, 2), "recall@500": round(self.recall, 4),
                "mpjpe_matched": round(self.mpjpe, 2),
                "pcp_per_part": {n: [round(float(v), 2) for v in self.per_part[list(self.evaluated), k]]
                                 for k, n in enumerate(SHELF_PART_NAMES)}}


def group_by_frame(joints: np.ndarray, frame: np.ndarray, frames: Sequence[int]) -> list[np.ndarray]:
    """Split stacked predictions (K, J, 3) with their frame indices (K,) into one (P_f, J, 3) per frame."""
    joints, frame = np.asarray(joints, dtype=np.float64), np.asarray(frame)
    if len(joints) != len(frame):
        raise MetricsError(f"{len(joints)} predictions but {len(frame)} frame indices")
    return [joints[frame == f] for f in frames]


def shelf_pcp(preds: Sequence[np.ndarray], gt: np.ndarray, alpha: float = 0.5,
              recall_threshold: float = 500.0, evaluated: tuple[int, ...] = (0, 1, 2)) -> ShelfPCP:
    """PCP3D with the Shelf/Campus protocol (VoxelPose, MVPose).

    For each frame and each GT actor present, the prediction with the lowest MPJPE is scored on the 9 limbs
    and the torso (predicted vs GT mid-hip, and joint 12); a part is correct if the mean of its two endpoint
    errors is <= alpha x GT part length. An actor with no prediction in a frame scores 0 on all parts.

    Args:
        preds: per frame, (P_f, 14, 3) predictions in Shelf-14 order.
        gt: (A, F, 14, 3) GT, NaN where an actor is absent.
        evaluated: actors averaged (the Shelf protocol scores actors 1-3); an actor absent from every
            frame has NaN PCP and is left out of the average.
    """
    gt = np.asarray(gt, dtype=np.float64)
    if gt.ndim != 4 or gt.shape[2:] != (14, 3):
        raise MetricsError(f"gt must have shape (A, F, 14, 3), got {gt.shape}")
    if len(preds) != gt.shape[1]:
        raise MetricsError(f"{len(preds)} prediction frames for {gt.shape[1]} GT frames")
    n_actors = gt.shape[0]
    correct = np.zeros((n_actors, len(SHELF_PART_NAMES)))
    total = np.zeros(n_actors)
    matched = present = 0
    matched_err: list[float] = []
    for f, pred in enumerate(preds):
        pred = _check_people(pred, f"prediction of frame {f}") if len(pred) else np.zeros((0, 14, 3))
        for a in range(n_actors):
            g = gt[a, f]
            if not np.isfinite(g).all():
                continue
            present += 1
            total[a] += 1
            if len(pred) == 0:
                continue
            costs = mpjpe_matrix(pred, g[None])[:, 0]
            best = int(np.argmin(costs))
            if costs[best] < recall_threshold:
                matched += 1
                matched_err.append(float(costs[best]))
            p = pred[best]
            correct[a, :9] += limb_correct(p[None], g[None], SHELF_LIMBS, alpha)[0]
            p_hip, g_hip = 0.5 * (p[2] + p[3]), 0.5 * (g[2] + g[3])
            e = 0.5 * (np.linalg.norm(p_hip - g_hip) + np.linalg.norm(p[12] - g[12]))
            correct[a, 9] += float(e <= alpha * np.linalg.norm(g_hip - g[12]))
    with np.errstate(invalid="ignore", divide="ignore"):
        per_part = 100.0 * correct / total[:, None]
    per_actor = per_part.mean(axis=1)
    return ShelfPCP(per_actor=per_actor, per_part=per_part,
                    average=float(np.nanmean(per_actor[list(evaluated)])) if np.isfinite(
                        per_actor[list(evaluated)]).any() else float("nan"),
                    recall=matched / max(present, 1),
                    mpjpe=float(np.mean(matched_err)) if matched_err else float("nan"),
                    evaluated=tuple(evaluated))


# --------------------------------------------------------------------------------------------------
# General multi-person evaluation (one-to-one matching)
def average_precision(pred_to_gt_error: np.ndarray, scores: np.ndarray, gt_ids: np.ndarray, total_gt: int,
                      threshold: float) -> float:
    """VoxelPose AP: predictions ranked by score claim their nearest GT if its MPJPE is under `threshold`.

    Args:
        pred_to_gt_error: (N,) MPJPE of each prediction to its nearest GT; scores: (N,);
        gt_ids: (N,) global id of that GT (-1 if none); total_gt: number of GT people over all frames.
    """
    order = np.argsort(-np.asarray(scores), kind="stable")
    claimed: set[int] = set()
    tp = np.zeros(len(order))
    for rank, i in enumerate(order):
        if pred_to_gt_error[i] < threshold and gt_ids[i] >= 0 and gt_ids[i] not in claimed:
            tp[rank] = 1.0
            claimed.add(int(gt_ids[i]))
    if total_gt == 0 or len(order) == 0:
        return 0.0
    tp_cum = np.cumsum(tp)
    recall = tp_cum / total_gt
    precision = tp_cum / np.arange(1, len(order) + 1)
    precision = np.maximum.accumulate(precision[::-1])[::-1]  # monotone envelope
    recall = np.concatenate([[0.0], recall])
    return float(np.sum((recall[1:] - recall[:-1]) * precision))


@dataclass
class PoseMetrics:
    """Results of `evaluate_frames` (units of the inputs; PCP, PCK, AP, recall as fractions in [0, 1])."""
    mpjpe: float
    per_joint_mpjpe: np.ndarray
    per_person_mpjpe: dict[int, float]
    pcp: float
    per_limb_pcp: np.ndarray
    per_person_pcp: dict[int, float]
    pck: float
    recall: float
    ap: dict[float, float]
    matched: int
    total_gt: int
    joint_names: tuple[str, ...] = field(default=())

    def as_dict(self) -> dict:
        per_joint = self.per_joint_mpjpe.round(2).tolist()
        return {"mpjpe": round(self.mpjpe, 2), "pcp": round(self.pcp, 4), "pck": round(self.pck, 4),
                "recall": round(self.recall, 4), **{f"ap@{k:g}": round(v, 4) for k, v in self.ap.items()},
                "matched": self.matched, "total_gt": self.total_gt,
                "per_joint_mpjpe": dict(zip(self.joint_names, per_joint)) if self.joint_names else per_joint,
                "per_person_mpjpe": {str(k): round(v, 2) for k, v in self.per_person_mpjpe.items()},
                "per_person_pcp": {str(k): round(v, 4) for k, v in self.per_person_pcp.items()}}


def evaluate_frames(preds: Sequence[np.ndarray], gts: Sequence[np.ndarray], bones: Sequence[tuple[int, int]],
                    *, gt_ids: Sequence[Sequence[int]] | None = None, scores: Sequence[np.ndarray] | None = None,
                    match_threshold: float = 500.0, pcp_alpha: float = 0.5, pck_threshold: float = 50.0,
                    ap_thresholds: Sequence[float] = AP_THRESHOLDS,
                    joint_names: Sequence[str] = ()) -> PoseMetrics:
    """Evaluate multi-person predictions against GT over frames.

    MPJPE, per-limb PCP (mean endpoint error < alpha x GT limb length, the close-interaction papers' rule)
    and PCK are computed over Hungarian-matched pairs; GT people left unmatched count against PCP and
    recall but not MPJPE (the convention of the field). AP@K is VoxelPose's.

    Args:
        preds: per frame (P_f, J, 3); gts: per frame (G_f, J, 3), NaN for absent joints.
        bones: limbs for PCP; gt_ids: per frame a persistent id per GT person (default: its index);
        scores: per frame (P_f,) confidences for AP (default 1).
    """
    if len(preds) != len(gts):
        raise MetricsError(f"{len(preds)} prediction frames for {len(gts)} GT frames")
    n_limbs = len(bones)
    errs: list[np.ndarray] = []
    limb_hits: list[np.ndarray] = []
    person_err: dict[int, list[float]] = {}
    person_pcp: dict[int, list[np.ndarray]] = {}
    near_err: list[float] = []
    near_id: list[int] = []
    all_scores: list[float] = []
    total_gt = matched = 0
    n_joints = next((np.asarray(x).shape[-2] for x in (*gts, *preds) if len(x)), len(joint_names))
    for f, (pred, gt) in enumerate(zip(preds, gts)):
        gt = _check_people(gt, f"gt of frame {f}") if len(gt) else np.zeros((0, n_joints, 3))
        pred = _check_people(pred, f"prediction of frame {f}") if len(pred) else np.zeros((0, n_joints, 3))
        ids = list(gt_ids[f]) if gt_ids is not None else list(range(len(gt)))
        s = np.ones(len(pred)) if scores is None else np.asarray(scores[f], dtype=np.float64)
        cost = mpjpe_matrix(pred, gt)
        if len(gt):
            nearest = np.argmin(cost, axis=1) if len(pred) else np.zeros(0, dtype=np.int64)
            near_err.extend(cost[np.arange(len(pred)), nearest].tolist())
            near_id.extend((total_gt + nearest).tolist())
        else:
            near_err.extend([np.inf] * len(pred))
            near_id.extend([-1] * len(pred))
        all_scores.extend(s.tolist())
        pi, gi, _ = match_people(pred, gt, match_threshold)
        total_gt += len(gt)
        matched += len(gi)
        for g in range(len(gt)):
            person_pcp.setdefault(ids[g], [])
        if len(gi):
            e = joint_errors(pred[pi], gt[gi])[np.arange(len(gi)), np.arange(len(gi))]
            errs.append(e)
            hits = limb_correct(pred[pi], gt[gi], bones, pcp_alpha, inclusive=False)
            limb_hits.append(hits)
            for k, g in enumerate(gi):
                seen = np.isfinite(e[k])
                person_err.setdefault(ids[g], []).append(float(e[k][seen].mean()) if seen.any() else np.nan)
                person_pcp[ids[g]].append(hits[k])
        unmatched = np.setdiff1d(np.arange(len(gt)), gi)
        if len(unmatched):
            present = limb_correct(gt[unmatched], gt[unmatched], bones, pcp_alpha)  # 1, or NaN if absent
            miss = np.where(np.isnan(present), np.nan, 0.0)
            limb_hits.append(miss)
            for k, g in enumerate(unmatched):
                person_pcp[ids[g]].append(miss[k])
    E = np.vstack(errs) if errs else np.zeros((0, n_joints))
    H = np.vstack(limb_hits) if limb_hits else np.zeros((0, n_limbs))
    with np.errstate(invalid="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)        # joints or limbs never matched: NaN
        finite = np.where(np.isfinite(E), E, np.nan)
        per_joint = np.nanmean(finite, axis=0) if len(E) else np.full(E.shape[1], np.nan)
        mpjpe = float(np.nanmean(finite)) if np.isfinite(finite).any() else float("nan")
        pck = float(np.nansum(E < pck_threshold) / max(np.sum(~np.isnan(E)), 1))
        per_limb = np.nanmean(H, axis=0) if len(H) else np.full(n_limbs, np.nan)
        pcp = float(np.nanmean(H)) if np.isfinite(H).any() else float("nan")
    near_err_a, near_id_a, score_a = np.array(near_err), np.array(near_id, dtype=np.int64), np.array(all_scores)
    ap = {float(k): average_precision(near_err_a, score_a, near_id_a, total_gt, k) for k in ap_thresholds}
    return PoseMetrics(
        mpjpe=mpjpe, per_joint_mpjpe=per_joint,
        per_person_mpjpe={k: float(np.nanmean(v)) for k, v in sorted(person_err.items())},
        pcp=pcp, per_limb_pcp=per_limb,
        per_person_pcp={k: float(np.nanmean(np.vstack(v))) if v else float("nan")
                        for k, v in sorted(person_pcp.items())},
        pck=pck, recall=matched / max(total_gt, 1), ap=ap, matched=matched, total_gt=total_gt,
        joint_names=tuple(joint_names))


# --------------------------------------------------------------------------------------------------
# Interpenetration of fitted people
# --------------------------------------------------------------------------------------------------

def people_shared_volume(body_model, frames: Sequence, voxel: float = 0.01) -> float:
    """Mean over frames of the volume (cm^3) shared by the posed meshes of different people (summed over
    pairs; `body.shared_volume`). Frames are PeopleFrames with SMPL parameters; frames with fewer than two
    people count as zero."""
    import torch

    from avatarpose_core.body.shared_volume import shared_volume

    volumes = []
    device = body_model.v_template.device
    for frame in frames:
        people = frame.people
        if len(people) < 2:
            volumes.append(0.0)
            continue
        params = {name: torch.as_tensor(np.stack([getattr(p, name)[:size] for p in people]), dtype=torch.float32,
                                        device=device)
                  for name, size in (("betas", body_model.num_betas), ("global_orient", None), ("body_pose", None),
                                     ("transl", None))}
        with torch.no_grad():
            vertices = body_model(**params).vertices
        volumes.append(shared_volume(vertices, body_model.faces, voxel))
    return float(np.mean(volumes)) if volumes else 0.0
