"""The camera-count, camera-loss and people-count tables of `bench.init_synth`.

- cameras: one synthetic capture per scene rendered with an 8-camera studio ring; its 2-, 3-, 4- and
  8-camera rigs are subsets of that ring (2: two cameras 90 degrees apart, 3: about 135/90/135 degrees,
  4: every other camera, 8: all), so every rig sees the very same detections in the views it has.
- camera loss: the 4-camera rig, one camera gone from the middle frame on (each camera in turn): MPJPE
  over the whole run and over the frames after the loss, as a ratio to the same run with all four.
- people: close groups of 3 to 5 people (`SceneConfig.group`: a second touching pair, someone standing
  beside them) seen by 4 cameras.
Every row gives recall, MPJPE and PCP (`init_synth.score`), the number of tracks, and ID switches: a GT
person matched (Hungarian, MPJPE under 500 mm, per frame) to another track id than at its previous match.
"""
from __future__ import annotations

import logging
import time
from dataclasses import replace

import numpy as np

from avatarpose_core.capture import MultiViewFrame
from avatarpose_core.init.initialiser import InitConfig, Initialiser
from avatarpose_core.metrics import match_people

log = logging.getLogger(__name__)

#: Camera subsets of the 8-camera ring (indices of cam0..cam7, 45 degrees apart).
RIGS = {2: (0, 2), 3: (0, 3, 5), 4: (0, 2, 4, 6), 8: tuple(range(8))}
TABLE_VARIANTS = ("triangulated", "smpl_fit_3d")


def id_switches(people_frames, gt_keypoints, threshold: float = 500.0) -> int:
    """Times a GT person is matched to a different track id than at its previous matched frame."""
    last: dict[int, int] = {}
    switches = 0
    for pf, gt in zip(people_frames, gt_keypoints):
        if not len(pf):
            continue
        rows, cols, _ = match_people(pf.joints_array() * 1000.0, np.asarray(gt) * 1000.0, threshold)
        for r, g in zip(rows, cols):
            tid = pf.people[r].track_id
            if g in last and last[g] != tid:
                switches += 1
            last[int(g)] = tid
    return switches


def _subset(frames: list[MultiViewFrame], names: list[str], drop: str | None = None, from_frame: int = 0
            ) -> list[MultiViewFrame]:
    """The frames seen by the cameras `names` only; `drop` is missing from frame `from_frame` on."""
    return [MultiViewFrame(f.index, f.stamp_ns, {n: f.views[n] for n in names
                                                  if not (n == drop and k >= from_frame)})
            for k, f in enumerate(frames)]


def _init(cameras, frames, variant: str, body_model) -> tuple[list, float]:
    """One variant of the initialiser over the frames: its PeopleFrames and seconds."""
    from avatarpose_core.bench.init_synth import VARIANTS
    init = Initialiser(cameras, InitConfig(**VARIANTS[variant]), body_model=body_model)
    t0 = time.perf_counter()
    out = init.process_window(frames)
    return out, time.perf_counter() - t0


class _Scored:
    """What `init_synth.score` reads of a capture: its GT keypoints (some frames) and skeleton."""

    def __init__(self, capture, gt_keypoints):
        self.gt_keypoints, self.skeleton = gt_keypoints, capture.skeleton


def _metrics(out, capture, seconds: float, keep=None) -> dict:
    """Scores of PeopleFrames `out` against the capture, over the frames `keep` (default all)."""
    from avatarpose_core.bench.init_synth import score
    keep = range(len(out)) if keep is None else keep
    result = score([out[k] for k in keep], _Scored(capture, [capture.gt_keypoints[k] for k in keep]))
    result.update(tracks=len({p.track_id for pf in out for p in pf.people}),
                  id_switches=id_switches(out, capture.gt_keypoints), seconds=round(seconds, 2),
                  nan_joints=int(sum(np.isnan(p.joints).any(-1).sum() for pf in out for p in pf.people)))
    return result


def _run(cameras, frames, capture, variant: str, body_model) -> dict:
    out, seconds = _init(cameras, frames, variant, body_model)
    return _metrics(out, capture, seconds)


def camera_tables(config, body_model, motion) -> tuple[dict, dict]:
    """(camera-count rows {n: {variant: metrics}}, camera-loss rows) of one scene."""
    from avatarpose_core.synth.scene import make_scene
    capture = make_scene(replace(config, cameras=8), body_model=body_model, motion=motion)
    names = list(capture.cameras)
    counts = {}
    for n, idx in RIGS.items():
        rig = [names[i] for i in idx]
        cams = {c: capture.cameras[c] for c in rig}
        frames = _subset(capture.frames, rig)
        counts[n] = {v: _run(cams, frames, capture, v, body_model) for v in TABLE_VARIANTS}
        log.info("%-18s %d cameras: %s", capture.motion_name, n,
                 "  ".join(f"{v} MPJPE {r['mpjpe']:.1f} recall {r['recall']:.3f}" for v, r in counts[n].items()))
    rig = [names[i] for i in RIGS[4]]
    cams = {c: capture.cameras[c] for c in rig}
    half = len(capture.frames) // 2
    after = list(range(half, len(capture.frames)))
    loss = {}
    for v in TABLE_VARIANTS:
        out, seconds = _init(cams, _subset(capture.frames, rig), v, body_model)
        full, full_after = _metrics(out, capture, seconds), _metrics(out, capture, seconds, after)
        lost, lost_after = [], []
        for name in rig:
            out, seconds = _init(cams, _subset(capture.frames, rig, name, half), v, body_model)
            lost.append(_metrics(out, capture, seconds))
            lost_after.append(_metrics(out, capture, seconds, after))
        mean = lambda rows: float(np.mean([r["mpjpe"] for r in rows]))  # noqa: E731
        loss[v] = {"mpjpe_all_cameras": full["mpjpe"], "mpjpe_after_all_cameras": full_after["mpjpe"],
                   "mpjpe_lost": [r["mpjpe"] for r in lost], "mpjpe_after_lost": [r["mpjpe"] for r in lost_after],
                   "recall_lost": [r["recall"] for r in lost],
                   "ratio_mean": round(mean(lost) / full["mpjpe"], 3),
                   "ratio_max": round(max(r["mpjpe"] for r in lost) / full["mpjpe"], 3),
                   "ratio_after_mean": round(mean(lost_after) / full_after["mpjpe"], 3),
                   "ratio_after_max": round(max(r["mpjpe"] for r in lost_after) / full_after["mpjpe"], 3)}
        log.info("%-18s one of 4 cameras lost at frame %d, %s: MPJPE x%.3f (worst x%.3f); after the loss x%.3f "
                 "(worst x%.3f)", capture.motion_name, half, v, loss[v]["ratio_mean"], loss[v]["ratio_max"],
                 loss[v]["ratio_after_mean"], loss[v]["ratio_after_max"])
    return counts, loss


def people_row(config, body_model) -> dict:
    """{variant: metrics} of one close-group capture (4 cameras)."""
    from avatarpose_core.synth.scene import make_scene
    capture = make_scene(config, body_model=body_model)
    row = {v: _run(capture.cameras, capture.frames, capture, v, body_model)
           for v in TABLE_VARIANTS}
    log.info("%-18s %d people: %s", capture.motion_name, config.people,
             "  ".join(f"{v} MPJPE {r['mpjpe']:.1f} recall {r['recall']:.3f} tracks {r['tracks']} "
                       f"ID switches {r['id_switches']}" for v, r in row.items()))
    return row


def mean_rows(rows: list[dict]) -> dict:
    """Per variant, the mean over scenes of each metric (lists and counts: summed where they count)."""
    out = {}
    for v in rows[0]:
        out[v] = {}
        for k, x in rows[0][v].items():
            if isinstance(x, (int, float)):
                vals = [r[v][k] for r in rows]
                out[v][k] = int(sum(vals)) if k in ("id_switches", "nan_joints") else round(float(np.mean(vals)), 3)
    return out
