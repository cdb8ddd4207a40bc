"""Statistics of 2D detections against projected ground truth, the same for real and synthetic data.

Matching is at candidate level (no grouping into people needed, so raw bottom-up candidates and our
per-person detections are measured alike): for each projected ground-truth joint, the nearest candidate
of the same joint type within `radius` x person height is its match; failing that, a candidate of the
mirrored type (left <-> right) within the radius counts as a swap; otherwise the joint is missed.
A person is missed in a view when fewer than `min_found` of its visible joints are matched or swapped
(their joints are then left out of the joint rates). Candidates near no ground-truth joint of their type
(or its mirror) are spurious; their spatial pattern is summarised by their distance to the nearest
ground-truth joint of any type (in that person's heights) and by how many joint types a view holds
spurious candidates of (whole phantom skeletons, or stray joints).

Joints compared: the 12 limb joints shared by Shelf's ground truth and BODY25 (`LIMB_JOINTS`); person
height is the bounding-box height of those joints in the image (detector.person_heights).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from avatarpose_core.body.joint_sets import get_joint_set

#: The 12 limb joints, in Shelf-14 order (its first 12), named in BODY25.
LIMB_JOINTS = ("RAnkle", "RKnee", "RHip", "LHip", "LKnee", "LAnkle", "RWrist", "RElbow", "RShoulder",
               "LShoulder", "LElbow", "LWrist")
#: Mirror of each of LIMB_JOINTS, as an index into LIMB_JOINTS.
LIMB_MIRROR = np.array([5, 4, 3, 2, 1, 0, 11, 10, 9, 8, 7, 6])


def limb_indices(skeleton: str) -> np.ndarray:
    """(12,) indices of LIMB_JOINTS in `skeleton` ("body25" or "coco17")."""
    names = get_joint_set(skeleton).names
    if skeleton == "body25":
        return np.array([names.index(n) for n in LIMB_JOINTS])
    coco = {"R": "right_", "L": "left_"}
    return np.array([names.index(coco[n[0]] + n[1:].lower()) for n in LIMB_JOINTS])


@dataclass
class DetectionTally:
    """Running counts over many views and frames (see the module docstring)."""

    radius: float = 0.1
    min_found: int = 3
    errors: list[float] = field(default_factory=list)
    matched_scores: list[float] = field(default_factory=list)
    spurious_scores: list[float] = field(default_factory=list)
    joints: int = 0
    missed: int = 0
    swapped: int = 0
    people: int = 0
    missed_people: int = 0
    spurious_distances: list[float] = field(default_factory=list)
    spurious_types: list[int] = field(default_factory=list)    # per view with any spurious candidate

    def add_view(self, gt_uv: np.ndarray, gt_valid: np.ndarray, candidates: list[np.ndarray]) -> None:
        """Count one view at one frame.

        Args:
            gt_uv: (P, 12, 2) projected ground-truth LIMB_JOINTS of the people in view.
            gt_valid: (P, 12) bool, joints in front of the camera and inside the image.
            candidates: 12 arrays (n_k, 3) of detected (x, y, score) for each of LIMB_JOINTS.
        """
        P = len(gt_uv)
        v = np.where(gt_valid, gt_uv[..., 1], np.nan)
        heights = np.fmax.reduce(v, axis=1, initial=-np.inf) - np.fmin.reduce(v, axis=1, initial=np.inf)
        used = [np.zeros(len(c), bool) for c in candidates]
        for p in range(P):
            h = heights[p]
            if gt_valid[p].sum() < 6 or not h > 0:
                continue
            found, rows = 0, []
            for k in np.flatnonzero(gt_valid[p]):
                d_same = self._distances(candidates[k], gt_uv[p, k])
                d_mirror = self._distances(candidates[LIMB_MIRROR[k]], gt_uv[p, k])
                near = d_same.size and d_same.min() <= self.radius * h
                if near:
                    i = int(d_same.argmin())
                    rows.append(("match", d_same[i] / h, candidates[k][i, 2]))
                    found += 1
                elif d_mirror.size and d_mirror.min() <= self.radius * h:
                    rows.append(("swap", 0.0, 0.0))
                    found += 1
                else:
                    rows.append(("miss", 0.0, 0.0))
                for kk, dd in ((k, d_same), (LIMB_MIRROR[k], d_mirror)):
                    if dd.size:
                        used[kk] |= dd <= self.radius * h
            self.people += 1
            if found < self.min_found:
                self.missed_people += 1
                continue
            for kind, err, score in rows:
                self.joints += 1
                if kind == "match":
                    self.errors.append(float(err))
                    self.matched_scores.append(float(score))
                elif kind == "swap":
                    self.swapped += 1
                else:
                    self.missed += 1
        types = 0
        for c, u in zip(candidates, used):
            self.spurious_scores.extend(c[~u, 2].tolist())
            types += int((~u).any())
            for x in c[~u, :2]:
                d = [np.linalg.norm(gt_uv[p][gt_valid[p]] - x, axis=1).min() / heights[p] for p in range(P)
                     if heights[p] > 0 and gt_valid[p].any()]
                self.spurious_distances.append(min(d) if d else float("inf"))
        if types:
            self.spurious_types.append(types)

    @staticmethod
    def _distances(cands: np.ndarray, point: np.ndarray) -> np.ndarray:
        if len(cands) == 0:
            return np.zeros(0)
        return np.linalg.norm(cands[:, :2] - point, axis=1)

    def summary(self) -> dict[str, float]:
        """The figures compared between real and synthetic data."""
        e = np.asarray(self.errors)
        ms, ss = np.asarray(self.matched_scores), np.asarray(self.spurious_scores)
        joints = max(self.joints, 1)
        return {
            "views_people": self.people,
            "joints": self.joints,
            "error_median": float(np.median(e)) if e.size else float("nan"),
            "error_p90": float(np.quantile(e, 0.9)) if e.size else float("nan"),
            "missed_joint_rate": self.missed / joints,
            "swap_rate": self.swapped / joints,
            "missed_person_rate": self.missed_people / max(self.people, 1),
            "spurious_per_joint": len(ss) / joints,
            "score_matched_mean": float(ms.mean()) if ms.size else float("nan"),
            "score_matched_std": float(ms.std()) if ms.size else float("nan"),
            "score_spurious_mean": float(ss.mean()) if ss.size else float("nan"),
            "score_spurious_std": float(ss.std()) if ss.size else float("nan"),
            "spurious_distance_median": float(np.median(self.spurious_distances)) if self.spurious_distances
            else float("nan"),
            "spurious_within_height": float(np.mean(np.asarray(self.spurious_distances) <= 1.0))
            if self.spurious_distances else float("nan"),
            "spurious_joint_types": float(np.mean(self.spurious_types)) if self.spurious_types else float("nan"),
        }


def candidates_from_people(people_points: list[np.ndarray], skeleton: str) -> list[np.ndarray]:
    """Per-person detections (each (J, 3) x, y, score; score 0 = missing) -> 12 candidate arrays of
    LIMB_JOINTS, as a bottom-up detector would list them."""
    idx = limb_indices(skeleton)
    out = []
    for j in idx:
        rows = [p[j] for p in people_points if p[j, 2] > 0 and np.isfinite(p[j, :2]).all()]
        out.append(np.array(rows, dtype=np.float64).reshape(-1, 3))
    return out
