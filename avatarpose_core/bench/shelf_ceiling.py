"""What the Shelf detections allow: the best PCP that any triangulation of them can reach.

Issue 10 asks for an average PCP of 98.3 on Shelf from the 4D Association release's OpenPose detections.
Our output and 4D Association's both stop at 97.92. This benchmark asks whether the detections can give
more. For every annotated actor, frame and Shelf joint 0-11, it takes in each view the candidate of that
BODY_25 joint nearest to the annotation's projection, the choice most favourable to the score. Over every
subset of two or more views it triangulates those candidates (weighted DLT) and keeps the point nearest
the annotation among the subsets whose views agree: each member reprojects within `tau` metres at the
point's depth. Our triangulation's inlier threshold is 0.06 m. The limbs are scored with those points,
and the head and the torso are counted correct in every frame, so the figure is an upper bound.

No method that triangulates a joint from views that agree within `tau` can score above the ceiling for
that `tau`. An output that lies off every such triangulation (temporal smoothing, a body prior, or views
that disagree by more than `tau`) is not bounded by it.

    python -m avatarpose_core.bench.shelf_ceiling [--data DIR] [--taus 0.06,0.12,0.25,inf]

The last line is JSON: per `tau`, the average, per-actor and per-part ceilings.
"""
from __future__ import annotations

import argparse
import json
import logging
from itertools import combinations
from pathlib import Path

import numpy as np

from avatarpose_core.cameras import read_4da_calibration
from avatarpose_core.init.association import ViewGeometry
from avatarpose_core.init.openpose import DetectionFrame, read_detections
from avatarpose_core.init.skeletons import BODY25_TO_SHELF12
from avatarpose_core.init.triangulation import metric_reprojection_error, project, triangulate_dlt
from avatarpose_core.metrics import SHELF_LIMBS, SHELF_PART_NAMES
from avatarpose_core.shared_data import SHARED_DATA, read_arrays

log = logging.getLogger(__name__)

DEFAULT_DATA = SHARED_DATA / "shelf_4da"
FIRST_FRAME = 300
DEFAULT_TAUS = (0.06, 0.12, 0.25, float("inf"))
#: The 8 arm and leg limbs of `SHELF_LIMBS` (the 9th, the head, is counted correct, as is the torso).
LIMB_PARTS = 8


def view_subsets(num_views: int) -> np.ndarray:
    """(S, V) 0/1 masks of every subset of two or more of `num_views` views."""
    subsets = [s for k in range(2, num_views + 1) for s in combinations(range(num_views), k)]
    mask = np.zeros((len(subsets), num_views))
    for i, s in enumerate(subsets):
        mask[i, list(s)] = 1.0
    return mask


def nearest_candidates(P: np.ndarray, candidates: list[np.ndarray], X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per view, the candidate (rows u, v, score) nearest to the projection of X (3,): uv (V, 2), NaN where
    a view has none, and weights (V,), 0 there."""
    V = len(candidates)
    uv, w = np.full((V, 2), np.nan), np.zeros(V)
    proj, _ = project(P, X)
    for v, c in enumerate(candidates):
        if len(c):
            k = int(np.argmin(np.linalg.norm(c[:, :2] - proj[v], axis=1)))
            uv[v], w[v] = c[k, :2], max(float(c[k, 2]), 1e-3)   # a zero score still counts as a detection
    return uv, w


def best_agreeing_point(P: np.ndarray, focal: np.ndarray, uv: np.ndarray, w: np.ndarray, X: np.ndarray,
                        taus: tuple[float, ...], subsets: np.ndarray) -> np.ndarray:
    """(len(taus), 3) the triangulation nearest X over the view subsets whose members all reproject within
    tau metres of it (NaN where no subset of two seen views agrees)."""
    ws = subsets * w[None]
    uvs = np.broadcast_to(uv, (len(subsets),) + uv.shape)
    Y = triangulate_dlt(P[None], uvs, ws)                                      # (S, 3)
    err, depth = metric_reprojection_error(P, focal, Y, uvs)                   # (S, V)
    worst = np.where(ws > 0, np.where(depth > 0, np.nan_to_num(err, nan=np.inf), np.inf), 0.0).max(-1)
    usable = ((ws > 0).sum(-1) >= 2) & np.isfinite(Y).all(-1)
    dist = np.where(usable, np.linalg.norm(Y - X, axis=-1), np.inf)
    out = np.full((len(taus), 3), np.nan)
    for t, tau in enumerate(taus):
        d = np.where(worst < tau, dist, np.inf)
        if np.isfinite(d).any():
            out[t] = Y[int(np.argmin(d))]
    return out


def limb_ceiling(P: np.ndarray, focal: np.ndarray, frames_detections: list[list[DetectionFrame]], gt: np.ndarray,
                 taus: tuple[float, ...], actors: tuple[int, ...] = (0, 1, 2)) -> tuple[np.ndarray, np.ndarray]:
    """(len(taus), A, 8) limbs correct and (A,) frames present for the actors, with each joint at its best
    agreeing triangulation. `frames_detections[f][v]` is view v's detections at frame f; gt (A, F, 14, 3) m."""
    subsets = view_subsets(len(P))
    correct = np.zeros((len(taus), len(actors), LIMB_PARTS))
    total = np.zeros(len(actors))
    for f, views in enumerate(frames_detections):
        for i, a in enumerate(actors):
            g = gt[a, f]
            if not np.isfinite(g).all():
                continue
            total[i] += 1
            best = np.full((len(taus), 12, 3), np.nan)
            for j, b in enumerate(BODY25_TO_SHELF12):
                uv, w = nearest_candidates(P, [view.candidates[b] for view in views], g[j])
                best[:, j] = best_agreeing_point(P, focal, uv, w, g[j], taus, subsets)
            for p, (j, k) in enumerate(SHELF_LIMBS[:LIMB_PARTS]):
                err = 0.5 * (np.linalg.norm(best[:, j] - g[j], axis=-1) + np.linalg.norm(best[:, k] - g[k], axis=-1))
                correct[:, i, p] += np.nan_to_num(err, nan=np.inf) <= 0.5 * np.linalg.norm(g[j] - g[k])
    return correct, total


def ceiling_table(correct: np.ndarray, total: np.ndarray, taus: tuple[float, ...]) -> list[dict]:
    """Per tau: the per-part and per-actor ceilings (head and torso at 100) and their average."""
    rows = []
    for t, tau in enumerate(taus):
        per_part = np.concatenate([100.0 * correct[t] / total[:, None], np.full((len(total), 2), 100.0)], axis=1)
        per_actor = per_part.mean(axis=1)
        rows.append({"tau_m": None if not np.isfinite(tau) else tau, "average": round(float(per_actor.mean()), 2),
                     "per_actor": [round(float(x), 2) for x in per_actor],
                     "per_part": {name: [round(float(x), 2) for x in per_part[:, p]]
                                  for p, name in enumerate(SHELF_PART_NAMES)}})
    return rows


def parse_taus(text: str) -> tuple[float, ...]:
    try:
        taus = tuple(float(x) for x in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--taus wants comma-separated metres or inf, got {text!r}") from None
    if not taus or any(not t > 0 for t in taus):
        raise argparse.ArgumentTypeError(f"--taus must be positive, got {text!r}")
    return taus


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--data", type=Path, default=DEFAULT_DATA)
    parser.add_argument("--taus", type=parse_taus, default=DEFAULT_TAUS,
                        help="agreement thresholds, metres at the point's depth (default 0.06,0.12,0.25,inf)")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    if not args.data.exists():
        raise SystemExit(f"Shelf data not found at {args.data}")
    cameras = read_4da_calibration(args.data / "shelf" / "calibration.json")
    names = sorted(cameras, key=int)
    detections = [read_detections(args.data / "shelf" / "detection" / f"{n}.txt",
                                  cameras[n].width, cameras[n].height) for n in names]
    geometry = ViewGeometry.from_cameras([cameras[n] for n in names])
    gt_file = read_arrays(args.data / "shelf_gt_frames300_600_mm.npz", ("gt", "frames"), finite=("frames",))
    gt, frames = gt_file["gt"] / 1000.0, gt_file["frames"]
    per_frame = [[view[f - FIRST_FRAME] for view in detections] for f in frames]
    correct, total = limb_ceiling(geometry.P, geometry.focal, per_frame, gt, args.taus)
    rows = ceiling_table(correct, total, args.taus)
    for row in rows:
        log.info("agreement within %s: ceiling average PCP %.2f (actors 1-3 %s); L-forearm of actor 2 %.1f",
                 "any distance" if row["tau_m"] is None else f"{row['tau_m']:.2f} m", row["average"],
                 " / ".join(f"{x:.2f}" for x in row["per_actor"]), row["per_part"]["L-forearm"][1])
    result = {"benchmark": "shelf_ceiling", "frames": int(len(frames)), "head_and_torso": "counted correct",
              "candidate_per_view": "nearest to the annotation's projection", "ceilings": rows}
    print(json.dumps(result))
    return result


if __name__ == "__main__":
    main()
