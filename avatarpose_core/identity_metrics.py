"""Identity metrics of 3D multi-person tracks: IDF1 (Ristani et al. 2016) and CLEAR-MOT ID switches.

The counting is `motmetrics` (py-motmetrics, the implementation the MOT benchmarks use); this module only
forms its per-frame distance matrices from 3D skeletons. A prediction and a ground-truth person can match
in a frame when their mean per-joint distance (over the joints both have, `metrics.mpjpe_matrix`) is under
`threshold` (500 mm by default, the Shelf recall radius). Predictions of people the ground truth does not
annotate count as false positives, for every method alike.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from avatarpose_core.metrics import MetricsError, mpjpe_matrix

#: A frame of people: (ids (P,), joints (P, J, 3)).
PeopleOfFrame = tuple[np.ndarray, np.ndarray]


@dataclass(frozen=True)
class IdentityScores:
    """IDF1 / IDP / IDR in %, CLEAR-MOT ID switches and fragmentations, MOTA in %, and track counts."""
    idf1: float
    idp: float
    idr: float
    id_switches: int
    fragmentations: int
    mota: float
    tracks: int            # distinct predicted ids
    gt_ids: int            # distinct ground-truth ids

    def as_dict(self) -> dict:
        return {"idf1": round(self.idf1, 2), "idp": round(self.idp, 2), "idr": round(self.idr, 2),
                "id_switches": self.id_switches, "fragmentations": self.fragmentations,
                "mota": round(self.mota, 2), "tracks": self.tracks, "gt_ids": self.gt_ids}


def identity_scores(gt: Sequence[PeopleOfFrame], pred: Sequence[PeopleOfFrame],
                    threshold: float = 500.0) -> IdentityScores:
    """IDF1 and ID switches of predicted tracks against ground-truth tracks, frame by frame.

    Args:
        gt, pred: one (ids (P,), joints (P, J, 3)) per frame, the same frames in the same order; joints in
            the units of `threshold`, NaN where unknown.
        threshold: largest mean joint distance at which a prediction can match a ground-truth person.
    Raises:
        MetricsError: the sequences differ in length or a frame's ids and joints disagree.
    """
    import motmetrics as mm

    if len(gt) != len(pred):
        raise MetricsError(f"{len(gt)} ground-truth frames but {len(pred)} prediction frames")
    acc = mm.MOTAccumulator(auto_id=True)
    pred_ids: set[int] = set()
    gt_ids: set[int] = set()
    for f, ((g_id, g_x), (p_id, p_x)) in enumerate(zip(gt, pred)):
        g_id, p_id = np.asarray(g_id, dtype=np.int64), np.asarray(p_id, dtype=np.int64)
        if len(g_id) != len(g_x) or len(p_id) != len(p_x):
            raise MetricsError(f"frame {f}: ids and joints differ in length")
        if len(g_id) and len(p_id):
            d = mpjpe_matrix(np.asarray(p_x, dtype=np.float64), np.asarray(g_x, dtype=np.float64)).T  # (G, P)
            d = np.where(d < threshold, d, np.nan)
        else:
            d = np.zeros((len(g_id), len(p_id)))
        acc.update(g_id.tolist(), p_id.tolist(), d)
        pred_ids.update(p_id.tolist())
        gt_ids.update(g_id.tolist())
    summary = mm.metrics.create().compute(
        acc, metrics=["idf1", "idp", "idr", "num_switches", "num_fragmentations", "mota"], name="run")
    row = summary.iloc[0]

    def pct(x) -> float:
        return float(100.0 * x) if np.isfinite(x) else float("nan")
    return IdentityScores(idf1=pct(row["idf1"]), idp=pct(row["idp"]), idr=pct(row["idr"]),
                          id_switches=int(row["num_switches"]), fragmentations=int(row["num_fragmentations"]),
                          mota=pct(row["mota"]), tracks=len(pred_ids), gt_ids=len(gt_ids))


def frames_from_stacked(joints: np.ndarray, frame: np.ndarray, track: np.ndarray,
                        frames: Sequence[int]) -> list[PeopleOfFrame]:
    """Stacked predictions (K, J, 3) with frame (K,) and track (K,) indices -> one PeopleOfFrame per frame."""
    joints, frame, track = np.asarray(joints, dtype=np.float64), np.asarray(frame), np.asarray(track)
    if not len(joints) == len(frame) == len(track):
        raise MetricsError(f"{len(joints)} predictions, {len(frame)} frame and {len(track)} track indices")
    return [(track[frame == f], joints[frame == f]) for f in frames]


def frames_from_actors(gt: np.ndarray) -> list[PeopleOfFrame]:
    """(A, F, J, 3) ground truth, NaN where an actor is absent -> one PeopleOfFrame per frame (id = actor)."""
    gt = np.asarray(gt, dtype=np.float64)
    present = np.isfinite(gt).all(-1).any(-1)                  # (A, F)
    return [(np.nonzero(present[:, f])[0], gt[present[:, f], f]) for f in range(gt.shape[1])]
