"""Shelf benchmark of the initialisation stage: real OpenPose BODY_25 detections -> tracked 3D people.

Runs on the 4D Association release of Shelf (frames 300..600, 5 views, `../shared/data/shelf_4da`):
per-view PAF assembly, cross-view association, robust triangulation, tracking and temporal clean-up, then
the Shelf PCP3D protocol (`avatarpose_core.metrics.shelf_pcp`). The peer's 4D Association output is scored
with the same code in the same run.

Speed, two figures side by side:
  - per frame: frames per second of assembly + association + triangulation + tracking + clean-up (file
    parsing excluded), wall clock and CPU time; `--repeats N` runs the pipeline N times in this process
    and gives min / median / max;
  - whole process: `--processes N` times N fresh processes of this benchmark (interpreter start-up,
    imports, parsing, the pipeline and the scoring of both outputs, as a user runs it) and gives min /
    median / max of their wall and CPU seconds.
The peer's C++ (`evaluate_shelf` of 4D Association) cannot be rebuilt here: its source is not in
../shared/data. Its figures are constants, printed with the label "measured once on this machine type,
not in this run": 5.59 s for the whole process (the median of 4 runs alternating with this benchmark,
issue 12's review), and 301 frames in 4.9 s (../shared/data/README.md, which does not say what that
time includes, so no per-frame ratio is formed with it).

    python -m avatarpose_core.bench.shelf [--data DIR] [--frames A:B] [--head-rule ears|nose] [--out FILE.npz]
                                          [--smpl-fit] [--repeats N] [--processes N]

Scores, for ours and 4D Association alike: PCP, IDF1 / ID switches / MOTA (`identity_metrics`, a prediction
matches a ground-truth actor within 500 mm mean joint distance) and the number of track ids, on the whole
run and separately on frames 300-450 (where parameters are chosen) and 451-600 (held out), all in the JSON
under "ranges". `--frames A:B` (inclusive Shelf frame numbers) runs the pipeline on those frames only.

`--out` writes `joints (K, 14, 3)` mm in Shelf joint order, `frame (K,)` Shelf frame index, `track (K,)`.
Every joint of a prediction is filled: a joint no two views saw comes from the track's neighbouring frames
or its skeleton (`init.completion`), so a partly seen person has no NaN joints.
`--smpl-fit` also scores SMPL fitted to the tracks (windows of 30 frames; BODY_25 keypoints of the fit).
"""
from __future__ import annotations

import argparse
import json
import logging
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from avatarpose_core.cameras import read_4da_calibration
from avatarpose_core.init.association import ViewGeometry
from avatarpose_core.init.openpose import AssemblyConfig, DetectionFrame, assemble_people, read_detections
from avatarpose_core.init.sequence import TemporalConfig, TrackedSequence, clean_tracks, collect_tracks
from avatarpose_core.init.skeletons import HEAD_RULES, to_shelf14
from avatarpose_core.init.stitching import stitch_tracks
from avatarpose_core.init.tracking import MultiPersonTracker, TrackerConfig
from avatarpose_core.identity_metrics import frames_from_actors, frames_from_stacked, identity_scores
from avatarpose_core.metrics import group_by_frame, shelf_pcp
from avatarpose_core.shared_data import SHARED_DATA, read_arrays

log = logging.getLogger(__name__)

DEFAULT_DATA = SHARED_DATA / "shelf_4da"
FIRST_FRAME = 300
PEER_AVERAGE_PCP = 97.92   # the peer's published average under this protocol: checks the scorer
#: 4D Association's C++ speed on these detections; it cannot be re-run here (its source is not in
#: ../shared/data), so these are constants, never a baseline of this run.
PEER_LABEL = "measured once on this machine type, not in this run"
PEER_WHOLE_PROCESS_S = 5.59  # evaluate_shelf as a process: start-up, parsing, 301 frames, output (issue 12)
PEER_FRAMES_S = 4.9          # "301 frames in 4.9 s" (../shared/data/README.md): what it includes is not recorded
#: Parameters are chosen on the first range only; the second is held out (issue 10).
TUNING_FRAMES = (300, 450)
HELD_OUT_FRAMES = (451, 600)
IDENTITY_THRESHOLD_MM = 500.0


def parse_frames(text: str) -> tuple[int, int]:
    """"A:B" -> (A, B), inclusive Shelf frame numbers."""
    try:
        a, b = (int(x) for x in text.split(":"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--frames {text!r}: expected A:B, e.g. 300:450") from None
    if b < a:
        raise argparse.ArgumentTypeError(f"--frames {text!r}: B must not be before A")
    return a, b


def json_safe(x):
    """NaN (an actor absent from a range) as null, so that the printed line is strict JSON."""
    if isinstance(x, dict):
        return {k: json_safe(v) for k, v in x.items()}
    if isinstance(x, list):
        return [json_safe(v) for v in x]
    return None if isinstance(x, float) and not np.isfinite(x) else x


def score_range(joints: np.ndarray, frame: np.ndarray, track: np.ndarray, gt: np.ndarray, gt_frames: np.ndarray,
                first: int, last: int) -> dict:
    """PCP, identity scores and track count of stacked predictions on Shelf frames first..last (inclusive)."""
    keep = (gt_frames >= first) & (gt_frames <= last)
    frames, g = gt_frames[keep], gt[:, keep]
    inside = (frame >= first) & (frame <= last)
    j, f, t = joints[inside], frame[inside], track[inside]
    pcp = shelf_pcp(group_by_frame(j, f, frames), g)
    ids = identity_scores(frames_from_actors(g), frames_from_stacked(j, f, t, frames), IDENTITY_THRESHOLD_MM)
    return json_safe({"frames": [int(first), int(last)], **pcp.as_dict(), **ids.as_dict()})


def people_arrays(frame: DetectionFrame, config: AssemblyConfig) -> np.ndarray:
    """(P, 25, 3) (u, v, score) of the people assembled from one view's detections (no distortion on Shelf)."""
    people = assemble_people(frame, config)
    return np.stack([p.as_array() for p in people]).astype(np.float64) if people else np.zeros((0, 25, 3))


def run_pipeline(detections: list[list[DetectionFrame]], geometry: ViewGeometry,
                 tracker_config: TrackerConfig = TrackerConfig(),
                 temporal: TemporalConfig = TemporalConfig(),
                 assembly: AssemblyConfig = AssemblyConfig(),
                 use_candidates: bool = True, frames: range | None = None) -> tuple[TrackedSequence, float, float]:
    """Assemble, associate, triangulate, track and clean `frames` (indices into the detections, default all);
    returns the tracks over all frames of the detections (absent outside `frames`), wall and CPU seconds."""
    start, cpu_start = time.perf_counter(), time.process_time()
    tracker = MultiPersonTracker(geometry, 25, tracker_config)
    estimates: list = [[] for _ in range(len(detections[0]))]
    for f in (frames if frames is not None else range(len(detections[0]))):
        views = [people_arrays(view[f], assembly) for view in detections]
        candidates = [view[f].candidates for view in detections] if use_candidates else None
        estimates[f] = tracker.step(f, views, candidates)
    seq = stitch_tracks(collect_tracks(estimates, 25, tracker.confirmed_ids), tracker_config.identity)
    seq = clean_tracks(seq, temporal, "body25")
    return seq, time.perf_counter() - start, time.process_time() - cpu_start


def shelf_predictions(seq: TrackedSequence, head_rule: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Stacked Shelf-14 predictions in mm: joints (K, 14, 3), frame (K,) Shelf index, track (K,)."""
    shelf = to_shelf14(seq.joints, "body25", head_rule) * 1000.0          # (T, F, 14, 3)
    t, f = np.nonzero(seq.present & np.isfinite(shelf).all(-1).any(-1))
    return shelf[t, f], f + FIRST_FRAME, seq.track_ids[t]


def smpl_fitted(seq: TrackedSequence, window: int = 30) -> TrackedSequence:
    """The tracks replaced by the BODY_25 keypoints of SMPL fitted to them, window by window."""
    import torch

    from avatarpose_core.body import load_body_model
    from avatarpose_core.init.smpl_fit import fit_smpl_to_joints
    torch.set_num_threads(1)                       # small batches: threads only add overhead here
    model = load_body_model()
    joints = np.full_like(seq.joints, np.nan)
    for start in range(0, seq.joints.shape[1], window):
        frames = slice(start, start + window)
        rows = np.nonzero(seq.present[:, frames].any(1))[0]
        if len(rows) == 0:
            continue
        X = seq.joints[rows, frames]
        W = np.where(np.isfinite(X).all(-1), seq.joint_confidence[rows, frames], 0.0)   # filled joints: low
        fit = fit_smpl_to_joints(model, X, W, "body25")
        joints[rows, frames] = np.where(seq.present[rows, frames][..., None, None], fit.joints, np.nan)
    return TrackedSequence(seq.track_ids, joints, seq.present, seq.confidence, seq.joint_confidence)


def write_npz(path: Path, **arrays: np.ndarray) -> None:
    """Write atomically: a temporary file in the same folder, renamed when complete."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(suffix=".npz", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            np.savez(fh, **arrays)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def spread(values: list[float], digits: int = 2) -> dict:
    """min / median / max of repeated measurements, rounded."""
    v = sorted(values)
    return {"min": round(v[0], digits), "median": round(float(np.median(v)), digits), "max": round(v[-1], digits),
            "n": len(v)}


def whole_processes(n: int, argv: list[str]) -> dict:
    """Wall and CPU seconds of `n` fresh processes of this benchmark with `argv`, one after another."""
    walls, cpus, results = [], [], []
    for _ in range(n):
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        start = time.perf_counter()
        done = subprocess.run([sys.executable, "-m", "avatarpose_core.bench.shelf", *argv], capture_output=True,
                              text=True)
        walls.append(time.perf_counter() - start)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        if done.returncode != 0:
            raise SystemExit(f"bench.shelf child process failed:\n{done.stderr.strip()}")
        cpus.append(after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime)
        results.append(json.loads(done.stdout.strip().splitlines()[-1]))
    return {"wall_s": walls, "cpu_s": cpus, "results": results}


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--data", type=Path, default=DEFAULT_DATA)
    parser.add_argument("--frames", type=parse_frames, default=None, metavar="A:B",
                        help="run on Shelf frames A..B only (inclusive; default all, 300:600)")
    parser.add_argument("--head-rule", choices=HEAD_RULES, default="ears")
    parser.add_argument("--out", type=Path, default=None)
    parser.add_argument("--smpl-fit", action="store_true", help="also score SMPL fitted to the tracks")
    parser.add_argument("--repeats", type=int, default=1, help="runs of the pipeline in this process (per-frame spread)")
    parser.add_argument("--processes", type=int, default=0,
                        help="time this many fresh processes of the benchmark instead (whole-process spread)")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    if not args.data.exists():
        raise SystemExit(f"Shelf data not found at {args.data}")
    if args.processes > 0:
        return main_processes(args)

    cameras = read_4da_calibration(args.data / "shelf" / "calibration.json")
    names = sorted(cameras, key=int)
    t0 = time.perf_counter()
    detections = [read_detections(args.data / "shelf" / "detection" / f"{n}.txt",
                                  cameras[n].width, cameras[n].height) for n in names]
    parse_s = time.perf_counter() - t0
    geometry = ViewGeometry.from_cameras([cameras[n] for n in names])
    first, last = args.frames or (FIRST_FRAME, FIRST_FRAME + len(detections[0]) - 1)
    if first < FIRST_FRAME or last >= FIRST_FRAME + len(detections[0]):
        raise SystemExit(f"--frames {first}:{last}: the detections hold Shelf frames {FIRST_FRAME}:"
                         f"{FIRST_FRAME + len(detections[0]) - 1}")
    run_frames = range(first - FIRST_FRAME, last - FIRST_FRAME + 1)
    num_frames = len(run_frames)
    runs = [run_pipeline(detections, geometry, frames=run_frames) for _ in range(max(1, args.repeats))]
    seq = runs[0][0]
    fps = [num_frames / wall for _, wall, _ in runs]
    cpu_fps = [num_frames / cpu for _, _, cpu in runs]
    t0 = time.perf_counter()
    joints, frame, track = shelf_predictions(seq, args.head_rule)
    gt_file = read_arrays(args.data / "shelf_gt_frames300_600_mm.npz", ("gt", "frames"), finite=("frames",))
    gt, frames = gt_file["gt"], gt_file["frames"]
    run_gt = (frames >= first) & (frames <= last)
    ours = shelf_pcp(group_by_frame(joints, frame, frames[run_gt]), gt[:, run_gt])
    peer = read_arrays(args.data / "pred_4DA_shelf14_mm.npz", ("joints", "frame", "track"), finite=("frame",))
    theirs = shelf_pcp(group_by_frame(peer["joints"], peer["frame"], frames), gt)
    ranges = {}
    for lo, hi in (TUNING_FRAMES, HELD_OUT_FRAMES, (first, last)):
        lo, hi = max(lo, first), min(hi, last)
        if lo <= hi and f"{lo}:{hi}" not in ranges:
            ranges[f"{lo}:{hi}"] = {
                "ours": score_range(joints, frame, track, gt, frames, lo, hi),
                "peer_4da": score_range(peer["joints"], peer["frame"], peer["track"], gt, frames, lo, hi)}
    score_s = time.perf_counter() - t0
    log.info("Shelf, %d frames (%d:%d), %d views, head rule %r", num_frames, first, last, len(names),
             args.head_rule)
    for label, r in (("ours", ours), ("4DA peer", theirs)):
        log.info("%-9s PCP actors 1-3 %s  average %.2f  recall %.3f  MPJPE %.1f mm", label,
                 " / ".join(f"{v:.2f}" for v in r.per_actor[:3]), r.average, r.recall, r.mpjpe)
    for key, both in ranges.items():
        for label in ("ours", "peer_4da"):
            r = both[label]
            log.info("frames %-8s %-8s PCP %.2f  IDF1 %.2f  ID switches %d  MOTA %.2f  tracks %d", key, label,
                     r["pcp_average"], r["idf1"], r["id_switches"], r["mota"], r["tracks"])
    per_frame, per_frame_cpu = spread(fps, 1), spread(cpu_fps, 1)
    log.info("per frame (parsing excluded): %.1f frames/s wall (min %.1f, max %.1f over %d runs), %.1f frames/s of "
             "CPU time; parsing %.2f s, scoring both outputs %.2f s", per_frame["median"], per_frame["min"],
             per_frame["max"], per_frame["n"], per_frame_cpu["median"], parse_s, score_s)
    log.info("4D Association's C++ (%s): 301 frames in %.1f s (scope not recorded); whole process %.2f s",
             PEER_LABEL, PEER_FRAMES_S, PEER_WHOLE_PROCESS_S)
    scorer_ok = abs(theirs.average - PEER_AVERAGE_PCP) < 0.005
    if not scorer_ok:
        log.warning("scorer check FAILED: the peer's output scores %.2f, expected %.2f", theirs.average,
                    PEER_AVERAGE_PCP)
    if args.smpl_fit:
        t0 = time.perf_counter()
        fitted = smpl_fitted(seq)
        fit_s = time.perf_counter() - t0
        j, f, _ = shelf_predictions(fitted, args.head_rule)
        smpl = shelf_pcp(group_by_frame(j, f, frames[run_gt]), gt[:, run_gt])
        log.info("SMPL fit  PCP actors 1-3 %s  average %.2f  MPJPE %.1f mm  (%.1f s)",
                 " / ".join(f"{v:.2f}" for v in smpl.per_actor[:3]), smpl.average, smpl.mpjpe, fit_s)
    if args.out is not None:
        write_npz(args.out, joints=joints, frame=frame, track=track)
        log.info("wrote %s (%d predictions, %d tracks)", args.out, len(joints), len(np.unique(track)))
    result = {"benchmark": "shelf", "frames": num_frames, "frame_range": [first, last], "head_rule": args.head_rule,
              "ours": ours.as_dict(), "peer_4da": theirs.as_dict(), "ranges": ranges,
              "identity_match": f"mean joint distance < {IDENTITY_THRESHOLD_MM:.0f} mm (motmetrics)",
              "scorer_check": {"peer_average": round(theirs.average, 2), "expected": PEER_AVERAGE_PCP, "ok": scorer_ok},
              "fps": per_frame["median"], "fps_spread": per_frame,
              "cpu_fps": per_frame_cpu["median"], "parse_s": round(parse_s, 2), "score_s": round(score_s, 2),
              "peer_speed": {"frames_s": PEER_FRAMES_S, "whole_process_s": PEER_WHOLE_PROCESS_S, "label": PEER_LABEL},
              "tracks": int(len(seq.track_ids))}
    if args.smpl_fit:
        result["smpl_fit"] = {**smpl.as_dict(), "seconds": round(fit_s, 1)}
    print(json.dumps(result))
    return result


def main_processes(args: argparse.Namespace) -> dict:
    """`--processes N`: the whole-process figure, with the per-frame figure of the same processes beside it."""
    child = ["--data", str(args.data), "--head-rule", args.head_rule]
    runs = whole_processes(args.processes, child)
    wall, cpu = spread(runs["wall_s"]), spread(runs["cpu_s"])
    fps = spread([r["fps"] for r in runs["results"]], 1)
    first = runs["results"][0]
    ratio = spread([PEER_WHOLE_PROCESS_S / w for w in runs["wall_s"]])
    log.info("Shelf, %d frames: ours PCP average %.2f (4DA %.2f, same scorer)", first["frames"],
             first["ours"]["pcp_average"], first["peer_4da"]["pcp_average"])
    log.info("whole process (start-up, parsing, pipeline, scoring both outputs), %d fresh processes: "
             "%.2f s wall (min %.2f, max %.2f), %.2f s CPU", wall["n"], wall["median"], wall["min"], wall["max"],
             cpu["median"])
    log.info("per frame in the same processes (parsing excluded): %.1f frames/s (min %.1f, max %.1f)",
             fps["median"], fps["min"], fps["max"])
    log.info("4D Association's evaluate_shelf, whole process: %.2f s (%s): ours %.2f x as fast (min %.2f, max %.2f)",
             PEER_WHOLE_PROCESS_S, PEER_LABEL, ratio["median"], ratio["min"], ratio["max"])
    result = {"benchmark": "shelf_processes", "processes": args.processes, "frames": first["frames"],
              "ours_pcp_average": first["ours"]["pcp_average"], "peer_pcp_average": first["peer_4da"]["pcp_average"],
              "whole_process_wall_s": wall, "whole_process_cpu_s": cpu, "per_frame_fps": fps,
              "parse_s": spread([r["parse_s"] for r in runs["results"]]),
              "score_s": spread([r["score_s"] for r in runs["results"]]),
              "peer_whole_process_s": PEER_WHOLE_PROCESS_S, "peer_label": PEER_LABEL,
              "peer_whole_process_ratio": ratio,
              "load_1min": round(os.getloadavg()[0], 2)}
    print(json.dumps(result))
    return result


if __name__ == "__main__":
    main()
