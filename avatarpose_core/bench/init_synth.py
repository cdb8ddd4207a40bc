"""Initialisation on synthetic close-interaction captures: triangulated joints, the SMPL fit, the 2D fit.

For each scene (`avatarpose_core.synth.scene.make_scene`: the procedural contact motions and, where
../shared/data is present, the three CMU two-person takes), the initialiser runs on the simulated detector's
keypoints three ways: tracking + triangulation only, + SMPL fitted to the 3D joints, + the paper's "SMPL
fitted to 2D" baseline. Each is scored against the scene's ground-truth keypoints in the detector's joint
set (millimetres): MPJPE over Hungarian-matched people, per-limb PCP (body limbs: the face and toe bones
are left out), AP@50, recall, PCK@50 mm; the SMPL fits also by the volume their people's meshes share
(cm^3 per frame, `metrics.people_shared_volume`). Then three tables:

- cameras: one synthetic capture per scene rendered with an 8-camera studio ring; its 2-, 3-, 4- and
  8-camera rigs are subsets of that ring (2: two cameras 90 degrees apart, 3: about 135/90/135 degrees,
  4: every other camera, 8: all), so every rig sees the very same detections in the views it has.
- camera loss: the 4-camera rig, one camera gone from the middle frame on (each camera in turn): MPJPE
  over the whole run and over the frames after the loss, as a ratio to the same run with all four.
- people: close groups of 3 to 5 people (`SceneConfig.group`: a second touching pair, someone standing
  beside them) seen by 4 cameras.
Every row gives recall, MPJPE and PCP (`score`), the number of tracks, and ID switches: a GT
person matched (Hungarian, MPJPE under 500 mm, per frame) to another track id than at its previous match.
`--quick` runs 8 frames of the first scene of each list; `--tables` picks what runs.

    python -m avatarpose_core.bench.init_synth [--quick] [--tables scenes,cameras,people] [--frames 16]
        [--cameras 4] [--scenes hug,18_01.bvh+19_01.bvh,...] [--camera-scenes ...] [--people-scenes ...]
        [--people-counts 3,4,5]
"""
from __future__ import annotations

import argparse
import json
import logging
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch

from avatarpose_core.body import get_joint_set, load_body_model
from avatarpose_core.capture import MultiViewFrame
from avatarpose_core.init.initialiser import InitConfig, Initialiser
from avatarpose_core.identity_metrics import identity_scores
from avatarpose_core.metrics import evaluate_frames, people_shared_volume
from avatarpose_core.shared_data import SHARED_DATA

log = logging.getLogger(__name__)
IDENTITY_THRESHOLD_MM = 500.0

# Scored in the detector's joint set, so the SMPL variants publish the fitted mesh's keypoints in it.
VARIANTS = {"triangulated": dict(fit_smpl=False), "smpl_fit_3d": dict(fit_smpl=True, output_joints="skeleton"),
            "smpl_fit_2d": dict(fit_smpl=True, refine_2d=True, output_joints="skeleton")}


#: PCP is scored on the body's limbs; the few-centimetre face and toe bones of BODY_25/COCO would dominate it.
SMALL_PARTS = ("eye", "ear", "smalltoe", "small_toe", "heel")


def pcp_limbs(joint_set: str) -> list[tuple[int, int]]:
    js = get_joint_set(joint_set)
    small = [any(p in n.lower() for p in SMALL_PARTS) for n in js.names]
    return [(a, b) for a, b in js.bones if not small[a] and not small[b]]


def score(people_frames, capture) -> dict:
    """Metrics (mm) of one variant's PeopleFrames against the capture's GT keypoints; identity (IDF1, ID
    switches, track ids) with a match under 500 mm mean joint distance, as bench.shelf."""
    preds = [pf.joints_array() * 1000.0 if len(pf) else np.zeros((0, len(capture.gt_keypoints[0][0]), 3))
             for pf in people_frames]
    scores = [np.array([p.confidence for p in pf.people]) for pf in people_frames]
    gts = [g * 1000.0 for g in capture.gt_keypoints]
    js = get_joint_set(capture.skeleton)
    m = evaluate_frames(preds, gts, pcp_limbs(capture.skeleton), scores=scores, joint_names=js.names)
    ids = identity_scores([(np.arange(len(g)), g) for g in gts],
                          [(np.array([p.track_id for p in pf.people], dtype=np.int64), x)
                           for pf, x in zip(people_frames, preds)], IDENTITY_THRESHOLD_MM)
    return {"mpjpe": round(m.mpjpe, 1), "pcp": round(100 * m.pcp, 2), "ap@50": round(m.ap[50.0], 4),
            "recall": round(m.recall, 4), "pck@50": round(m.pck, 4),
            "idf1": round(ids.idf1, 2), "id_switches": ids.id_switches, "tracks": ids.tracks}


def run_scene(config, body_model) -> dict:
    from avatarpose_core.synth.scene import make_scene
    t0 = time.perf_counter()
    capture = make_scene(config, body_model=body_model)
    result = {"motion": capture.motion_name, "people": config.people, "cameras": config.cameras,
              "frames": config.frames, "render_s": round(time.perf_counter() - t0, 1)}
    for name, options in VARIANTS.items():
        init = Initialiser(capture.cameras, InitConfig(**options), body_model=body_model)
        t0 = time.perf_counter()
        out = init.process_window(capture.frames)
        result[name] = {**score(out, capture), "seconds": round(time.perf_counter() - t0, 2)}
        if options["fit_smpl"]:   # meshes exist only for the SMPL fits
            result[name]["penetration_cm3"] = round(people_shared_volume(body_model, out), 2)
        log.info("%-18s %-13s MPJPE %6.1f mm  PCP %6.2f  AP@50 %.3f  recall %.3f  IDF1 %.1f  ID sw %d  tracks %d "
                 "(%.1f s)", capture.motion_name, name, result[name]["mpjpe"], result[name]["pcp"],
                 result[name]["ap@50"], result[name]["recall"], result[name]["idf1"], result[name]["id_switches"],
                 result[name]["tracks"], result[name]["seconds"])
    return result


#: Camera subsets of the 8-camera ring (indices of cam0..cam7, 45 degrees apart).
RIGS = {2: (0, 2), 3: (0, 3, 5), 4: (0, 2, 4, 6), 8: tuple(range(8))}
TABLE_VARIANTS = ("triangulated", "smpl_fit_3d")


def _subset(frames: list[MultiViewFrame], names: list[str], drop: str | None = None, from_frame: int = 0
            ) -> list[MultiViewFrame]:
    """The frames seen by the cameras `names` only; `drop` is missing from frame `from_frame` on."""
    return [MultiViewFrame(f.index, f.stamp_ns, {n: f.views[n] for n in names
                                                  if not (n == drop and k >= from_frame)})
            for k, f in enumerate(frames)]


def _init(cameras, frames, variant: str, body_model) -> tuple[list, float]:
    """One variant of the initialiser over the frames: its PeopleFrames and seconds."""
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
    keep = range(len(out)) if keep is None else keep
    result = score([out[k] for k in keep], _Scored(capture, [capture.gt_keypoints[k] for k in keep]))
    result.update(seconds=round(seconds, 2),  # tracks and ID switches from `score` (motmetrics)
                  nan_joints=int(sum(np.isnan(p.joints).any(-1).sum() for pf in out for p in pf.people)))
    return result


def _run(cameras, frames, capture, variant: str, body_model) -> dict:
    out, seconds = _init(cameras, frames, variant, body_model)
    return _metrics(out, capture, seconds)


def scene_camera_tables(config, body_model, motion) -> tuple[dict, dict]:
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


CMU_DIR = SHARED_DATA / "cmu_interaction"


CMU_PAIRS = "18_01.bvh+19_01.bvh,20_11.bvh+21_11.bvh,22_01.bvh+23_01.bvh"
DEFAULT_SCENES = "hug,arm_over_shoulder,dance_hold" + (f",{CMU_PAIRS}" if CMU_DIR.is_dir() else "")
CAMERA_SCENES = "hug,dance_hold" + (",18_01.bvh+19_01.bvh" if CMU_DIR.is_dir() else "")
PEOPLE_SCENES = "hug,dance_hold"
TABLES = ("scenes", "cameras", "people")


def scene_motion(scene: str) -> tuple[str, ...]:
    """A procedural motion name, or the two BVH paths of 'A.bvh+B.bvh'."""
    if "+" not in scene:
        return (scene,)
    paths = [Path(p) if Path(p).exists() else CMU_DIR / p for p in scene.split("+")]
    missing = [str(p) for p in paths if not p.exists()]
    if missing:
        raise SystemExit(f"init_synth: BVH file(s) not found: {', '.join(missing)}")
    return tuple(str(p) for p in paths)


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--scenes", default=DEFAULT_SCENES,
                        help="comma-separated procedural motions and/or BVH pairs 'A.bvh+B.bvh' (looked up in "
                             "../shared/data/cmu_interaction when not found as given), e.g. 18_01.bvh+19_01.bvh")
    parser.add_argument("--people", type=int, default=2)
    parser.add_argument("--frames", type=int, default=16)
    parser.add_argument("--cameras", type=int, default=4)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--threads", type=int, default=1, help="torch threads (1 is fastest for these sizes)")
    parser.add_argument("--tables", default=",".join(TABLES), help=f"comma-separated, of {', '.join(TABLES)}")
    parser.add_argument("--camera-scenes", default=CAMERA_SCENES, help="scenes of the camera-count table")
    parser.add_argument("--people-scenes", default=PEOPLE_SCENES,
                        help="procedural motions of the people-count table (close groups of 3, 4, 5)")
    parser.add_argument("--people-counts", default="3,4,5", help="group sizes of the people-count table")
    parser.add_argument("--quick", action="store_true", help="8 frames, the first scene of each list only")
    args = parser.parse_args(argv)
    tables = args.tables.split(",")
    if set(tables) - set(TABLES):
        parser.error(f"--tables: unknown {sorted(set(tables) - set(TABLES))}; choose from {', '.join(TABLES)}")
    lists = [a.split(",") for a in (args.scenes, args.camera_scenes, args.people_scenes)]
    frames = args.frames
    if args.quick:
        lists, frames = [x[:1] for x in lists], min(frames, 8)
    scenes, camera_scenes, people_scenes = lists
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    torch.set_num_threads(args.threads)
    from avatarpose_core.synth.scene import SceneConfig
    body_model = load_body_model()
    start = time.perf_counter()
    out: dict = {"benchmark": "init_synth", "frames": frames}
    if "scenes" in tables:
        results = [run_scene(SceneConfig(people=args.people, cameras=args.cameras, frames=frames,
                                          motion=scene_motion(scene), seed=args.seed), body_model)
                   for scene in scenes]
        out["scenes"] = results
        out["mean"] = {name: {k: round(float(np.mean([r[name][k] for r in results])), 3)
                              for k in ("mpjpe", "pcp", "ap@50", "recall", "pck@50", "idf1", "id_switches",
                                        "tracks", "penetration_cm3")
                              if k in results[0][name]} for name in VARIANTS}
    if "cameras" in tables:
        out.update(camera_table(camera_scenes, frames, args.seed, body_model))
    if "people" in tables:
        counts = [int(n) for n in args.people_counts.split(",")]
        out["people_count"] = people_table(people_scenes, counts, frames, args.seed, body_model)
    out["seconds"] = round(time.perf_counter() - start, 1)
    print(json.dumps(out))
    return out


def camera_table(scenes: list[str], frames: int, seed: int, body_model) -> dict:
    """The camera-count table and the camera-loss figures, averaged over `scenes`."""
    from avatarpose_core.synth.scene import SceneConfig, load_motion
    counts, losses = [], []
    for scene in scenes:
        config = SceneConfig(people=2, cameras=8, frames=frames, motion=scene_motion(scene), seed=seed)
        c, loss = scene_camera_tables(config, body_model, load_motion(config, body_model))
        counts.append(c)
        losses.append(loss)
    count_table = {str(n): mean_rows([c[n] for c in counts]) for n in RIGS}
    loss_table = {v: {k: round(float(np.mean([l[v][k] for l in losses])), 3)
                      for k in losses[0][v] if k.startswith(("ratio", "mpjpe_all", "mpjpe_after_all"))}
                  for v in TABLE_VARIANTS}
    for v in TABLE_VARIANTS:
        loss_table[v]["ratio_max_over_scenes"] = max(l[v]["ratio_max"] for l in losses)
    return {"camera_count": {"scenes": scenes, "rows": count_table, "per_scene": counts},
            "camera_loss": {"scenes": scenes, "summary": loss_table, "per_scene": losses}}


def people_table(scenes: list[str], counts: list[int], frames: int, seed: int, body_model) -> dict:
    """The people-count table: close groups of `counts` people (3 to 5), averaged over `scenes`."""
    from avatarpose_core.synth.scene import SceneConfig
    rows = {}
    for n in counts:
        per_scene = [people_row(SceneConfig(people=n, cameras=4, frames=frames, motion=(scene,),
                                                   seed=seed, group=True), body_model) for scene in scenes]
        rows[str(n)] = mean_rows(per_scene)
    return {"scenes": scenes, "rows": rows}


if __name__ == "__main__":
    main()
