"""Avatar-guided pose refinement on synthetic close-interaction captures: does it beat its initialisation?

    python -m avatarpose_core.bench.refine [--quick] [--jobs 2] [--frames 8] [--preset cpu_fast] [--out out]

Every capture runs with the same settings (no per-capture tuning): the three CMU two-person takes of
../shared/data (4 or 8 cameras; one with lens distortion and SAM-like mask errors), procedural contact
motions (one with loose clothing, so the people seen are not the body model that is fitted; one with 8
cameras; one with 3 people). Per capture and method, against the ground truth's 24 SMPL joints (mm):
MPJPE, PCP3D, AP@50, recall, the volume shared by the meshes of the people matched to the ground truth (cm^3
per frame, summed over pairs) and wall time:
`init` (triangulation + SMPL fit, the refinement's start), `fit2d` (the paper's SMPL-to-2D baseline),
`ours` (RefineConfig preset) and the ablations. The first capture's picture (two cameras: image with GT
white, init red, refined green; the rendered avatars) goes to OUT/refine_<capture>.png. JSON last:
`mpjpe_mm` and `penetration_cm3` keyed by method, averaged over the captures.
"""
from __future__ import annotations

import argparse
import json
import logging
import multiprocessing
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import torch

from avatarpose_core.avatar.evaluation import render_camera
from avatarpose_core.avatar.views import frame_bodies
from avatarpose_core.bench.avatar import write_png
from avatarpose_core.body import get_joint_set, load_body_model
from avatarpose_core.init.initialiser import InitConfig, Initialiser
from avatarpose_core.metrics import evaluate_frames, match_people, people_shared_volume
from avatarpose_core.people import PeopleFrame
from avatarpose_core.refine import ABLATIONS, RefineConfig, Refiner
from avatarpose_core.shared_data import SHARED_DATA
from avatarpose_core.synth.scene import SceneConfig, make_scene

log = logging.getLogger(__name__)
CMU = SHARED_DATA / "cmu_interaction"


@dataclass(frozen=True)
class Capture:
    name: str
    motion: tuple[str, ...]
    cameras: int = 4
    people: int = 2
    mask_errors: bool = False
    distortion: bool = False
    clothing: float = 0.0

    def scene(self, frames: int, seed: int) -> SceneConfig:
        motion = tuple(str(CMU / m) if m.endswith(".bvh") else m for m in self.motion)
        return SceneConfig(people=self.people, cameras=self.cameras, frames=frames, motion=motion, seed=seed,
                           mask_errors=self.mask_errors, distortion=self.distortion, clothing=self.clothing)


CAPTURES = (
    Capture("cmu_handshake", ("18_01.bvh", "19_01.bvh")),
    Capture("cmu_high_five", ("20_11.bvh", "21_11.bvh"), cameras=8),
    Capture("cmu_pull_up", ("22_01.bvh", "23_01.bvh"), mask_errors=True, distortion=True),
    Capture("hug_clothed", ("hug",), clothing=0.03),
    Capture("dance_hold", ("dance_hold",), cameras=8),
    Capture("arm_over_shoulder_3p", ("arm_over_shoulder",), people=3),
)
QUICK = ("cmu_handshake", "hug_clothed")
METHODS = ("init", "fit2d", "ours", *ABLATIONS)


def matched_people(people_frames, capture) -> list[PeopleFrame]:
    """Each frame's people that match a ground-truth person (Hungarian, 500 mm): the interpenetration is
    measured between them, so that a spurious duplicate of somebody (an init error scored by recall and AP)
    does not stand for contact."""
    out = []
    for pf, gt in zip(people_frames, capture.ground_truth):
        if not len(pf):
            out.append(pf)
            continue
        rows, _, _ = match_people(pf.joints_array() * 1000.0, gt.joints_array() * 1000.0, 500.0)
        out.append(PeopleFrame(pf.index, pf.stamp_ns, [pf.people[i] for i in rows]))
    return out


def score(people_frames, capture, body_model) -> dict:
    """Metrics (mm, cm^3) of PeopleFrames against the capture's ground-truth SMPL joints."""
    preds = [pf.joints_array() * 1000.0 if len(pf) else np.zeros((0, 24, 3)) for pf in people_frames]
    gts = [g.joints_array() * 1000.0 for g in capture.ground_truth]
    scores = [np.array([p.confidence for p in pf.people]) for pf in people_frames]
    m = evaluate_frames(preds, gts, get_joint_set("smpl24").bones, scores=scores)
    volume = people_shared_volume(body_model, matched_people(people_frames, capture))
    return {"mpjpe": round(m.mpjpe, 2), "pcp": round(100 * m.pcp, 2), "ap@50": round(m.ap[50.0], 4),
            "recall": round(m.recall, 4), "penetration_cm3": round(volume, 2)}


def _draw(image: np.ndarray, camera, people_frame, colour, thickness: int = 1) -> None:
    bones = get_joint_set("smpl24").bones
    for person in people_frame.people:
        uv = camera.project(person.joints)
        for a, b in bones:
            if np.isfinite(uv[[a, b]]).all():
                cv2.line(image, tuple(int(v) for v in uv[a].round()), tuple(int(v) for v in uv[b].round()), colour,
                         thickness, cv2.LINE_AA)


def picture(path: Path, capture, init, refined, result, body_model, renderer, frame: int = 0) -> Path:
    """Two cameras: the image with the GT (white), init (red) and refined (green) skeletons; the avatars."""
    tracks = sorted(result.avatars)
    people = refined[frame]
    tracks = [t for t in tracks if people.get(t) is not None]
    bodies = frame_bodies(body_model, [people], tracks, result.avatars[tracks[0]].deformer.config.hip_angle)[0]
    rows = []
    for name in list(capture.cameras)[:2]:
        view = capture.frames[frame][name]
        image = view.image.copy()
        _draw(image, view.camera, capture.ground_truth[frame], (255, 255, 255))
        _draw(image, view.camera, init[frame], (255, 40, 40))
        _draw(image, view.camera, refined[frame], (40, 255, 40))
        rgb, _ = render_camera(renderer, view.camera, [result.avatars[t] for t in tracks], bodies)
        rows.append(np.concatenate([image / 255.0, rgb], 1))
    write_png(path, np.concatenate(rows, 0))
    return path


def run_capture(capture: Capture, args, body_model, methods) -> dict:
    t0 = time.perf_counter()
    scene = make_scene(capture.scene(args.frames, args.seed), body_model=body_model)
    out = {"capture": capture.name, "cameras": capture.cameras, "people": capture.people, "frames": args.frames,
           "mask_errors": capture.mask_errors, "distortion": capture.distortion, "clothing": capture.clothing,
           "scene_s": round(time.perf_counter() - t0, 1), "methods": {}}
    t0 = time.perf_counter()
    init = Initialiser(scene.cameras, InitConfig(), body_model=body_model).process_window(scene.frames)
    out["methods"]["init"] = {**score(init, scene, body_model), "seconds": round(time.perf_counter() - t0, 1)}
    if "fit2d" in methods:
        t0 = time.perf_counter()
        fit2d = Initialiser(scene.cameras, InitConfig(refine_2d=True), body_model=body_model).process_window(scene.frames)
        out["methods"]["fit2d"] = {**score(fit2d, scene, body_model), "seconds": round(time.perf_counter() - t0, 1)}
    base = RefineConfig.preset(args.preset, seed=args.seed)
    for method in [m for m in methods if m not in ("init", "fit2d")]:
        config = base if method == "ours" else base.ablation(method)
        refiner = Refiner(body_model, config)
        t0 = time.perf_counter()
        result = refiner.refine(scene.frames, init, progress=False)
        seconds = time.perf_counter() - t0
        out["methods"][method] = {**score(result.people, scene, body_model), "seconds": round(seconds, 1)}
        if method == "ours" and args.picture and capture.name == args.picture:
            png = picture(Path(args.out) / f"refine_{capture.name}.png", scene, init, result.people, result,
                          body_model, refiner.renderer)
            out["picture"] = str(png)
    for method, r in out["methods"].items():
        log.info("%-22s %-13s MPJPE %6.1f mm  PCP %6.2f  AP@50 %.3f  shared %6.1f cm3  %5.1f s", capture.name, method,
                 r["mpjpe"], r["pcp"], r["ap@50"], r["penetration_cm3"], r["seconds"])
    return out


def _run_in_worker(capture: Capture, args, methods) -> dict:
    torch.set_num_threads(1)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    for name in ("avatarpose_core.avatar", "avatarpose_core.synth", "avatarpose_core.init", "avatarpose_core.refine"):
        logging.getLogger(name).setLevel(logging.WARNING)
    return run_capture(capture, args, load_body_model(), methods)


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help=f"captures {', '.join(QUICK)} and methods init, fit2d, ours")
    parser.add_argument("--captures", default=None, help="comma-separated capture names (default: all)")
    parser.add_argument("--methods", default=None, help=f"comma-separated, from {', '.join(METHODS)}")
    parser.add_argument("--frames", type=int, default=8)
    parser.add_argument("--preset", default="cpu_fast")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--threads", type=int, default=0, help="torch threads (0: torch's default, every core)")
    parser.add_argument("--jobs", type=int, default=1,
                        help="captures run in this many processes at once, one torch thread each (2 on 2 cores)")
    parser.add_argument("--out", default="out", help="folder of the picture")
    parser.add_argument("--picture", default="cmu_handshake", help="capture whose picture is written ('' none)")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    for name in ("avatarpose_core.avatar", "avatarpose_core.synth", "avatarpose_core.init", "avatarpose_core.refine"):
        logging.getLogger(name).setLevel(logging.WARNING)
    if args.threads > 0:
        torch.set_num_threads(args.threads)
    names = args.captures.split(",") if args.captures else list(QUICK if args.quick else (c.name for c in CAPTURES))
    unknown = set(names) - {c.name for c in CAPTURES}
    if unknown:
        raise SystemExit(f"bench.refine: unknown capture(s) {', '.join(sorted(unknown))}")
    methods = args.methods.split(",") if args.methods else (["init", "fit2d", "ours"] if args.quick else list(METHODS))
    if "init" not in methods:
        methods.insert(0, "init")
    if not CMU.is_dir() and any("bvh" in m for c in CAPTURES if c.name in names for m in c.motion):
        names = [n for n in names if not n.startswith("cmu_")]
        log.warning("bench.refine: %s not found; CMU captures skipped", CMU)
    start = time.perf_counter()
    chosen = [c for c in CAPTURES if c.name in names]
    if args.jobs > 1:   # one capture per process, one torch thread each: every core busy, same results
        with ProcessPoolExecutor(max_workers=args.jobs, mp_context=multiprocessing.get_context("spawn")) as pool:
            results = list(pool.map(_run_in_worker, chosen, [args] * len(chosen), [methods] * len(chosen)))
    else:
        body_model = load_body_model()
        results = [run_capture(c, args, body_model, methods) for c in chosen]
    mean = {m: {k: round(float(np.mean([r["methods"][m][k] for r in results])), 2)
                for k in ("mpjpe", "pcp", "ap@50", "recall", "penetration_cm3", "seconds")} for m in methods}
    summary = {
        "bench": "refine", "preset": args.preset, "frames": args.frames, "threads": torch.get_num_threads(),
        "captures": results, "mean": mean,
        "mpjpe_mm": {m: mean[m]["mpjpe"] for m in methods},
        "penetration_cm3": {m: mean[m]["penetration_cm3"] for m in methods},
        "ours_over_init_mpjpe": round(mean["ours"]["mpjpe"] / mean["init"]["mpjpe"], 3) if "ours" in mean else None,
        "wall_s": round(time.perf_counter() - start, 1),
    }
    for m in methods:
        print(f"  {m:14s} MPJPE {mean[m]['mpjpe']:6.1f} mm  PCP {mean[m]['pcp']:6.2f}  AP@50 {mean[m]['ap@50']:.3f}  "
              f"shared {mean[m]['penetration_cm3']:6.1f} cm3  {mean[m]['seconds']:6.1f} s")
    print(json.dumps(summary))
    return summary


if __name__ == "__main__":
    main()
