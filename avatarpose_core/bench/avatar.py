"""Avatar learning on a synthetic capture with ground-truth poses: held-out view quality versus wall time.

    python -m avatarpose_core.bench.avatar [--budget 120] [--preset cpu_fast] [--threads 1] [--out out]
                                           [--frames 8] [--size 256x192]

Makes a 2-person capture of a real handshake (CMU mocap 18_01/19_01 from ../shared/data; 5 cameras,
8 frames, 256x192 by default, exact masks), trains one avatar per person on cam0..cam3 with the ground-truth poses
for `--budget` seconds of training wall time (set-up and field initialisation included), and scores the
held-out cam4 along the way: PSNR inside the people's bounding box against the masked ground truth and
the IoU of rendered opacity > 0.5 with the union mask. Then times full-image rendering of the two
people with and without occupancy-grid skipping (the baseline, same run), saves the rendered held-out
view next to its ground truth as a PNG, and prints JSON on the last line. Target on 2 cores: >= 25 dB
within 120 s of training.
"""
from __future__ import annotations

import argparse
import json
import logging
import os
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
import torch

from avatarpose_core.avatar.evaluation import masked_target, render_camera, score_view
from avatarpose_core.avatar.renderer import LayeredRenderer
from avatarpose_core.avatar.trainer import AvatarTrainer, AvatarTrainerConfig
from avatarpose_core.avatar.views import frame_bodies
from avatarpose_core.body import load_body_model
from avatarpose_core.shared_data import SHARED_DATA
from avatarpose_core.synth.scene import SceneConfig, make_scene

TRAIN_CAMERAS = ("cam0", "cam1", "cam2", "cam3")
#: Real two-person motion capture (CMU subjects 18/19, a handshake), centred on the closest contact.
MOTION = ("cmu_interaction/18_01.bvh", "cmu_interaction/19_01.bvh")
DATA = SHARED_DATA
HELD_OUT = "cam4"


def write_png(path: Path, rgb: np.ndarray) -> None:
    """Write an RGB float image in [0, 1] atomically (temporary file, then rename)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    data = cv2.imencode(".png", (np.clip(rgb, 0, 1) * 255).round().astype(np.uint8)[..., ::-1])[1]
    fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".png.tmp")
    with os.fdopen(fd, "wb") as f:
        f.write(data.tobytes())
    os.chmod(tmp, 0o644)                 # mkstemp makes it private; a picture is for everyone to look at
    os.replace(tmp, path)


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--budget", type=float, default=120.0, help="training wall seconds")
    parser.add_argument("--preset", default="cpu_fast")
    parser.add_argument("--threads", type=int, default=1,
                        help="torch threads (default 1: on the shared 2-core machine 2 OpenMP threads ran "
                             "fewer training steps, 92 vs 322 in 30 s at load 2.5 and 3 vs 260 in 60 s at "
                             "load 7; 0 keeps torch's default)")
    parser.add_argument("--checkpoints", default="15,30,60,90,120", help="training seconds to score at")
    parser.add_argument("--out", default="out", help="folder of the PNG")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--frames", type=int, default=8, help="frames of the capture (smaller: a quick check)")
    parser.add_argument("--size", default="256x192", help="image size WxH of the capture (smaller: a quick check)")
    parser.add_argument("--device", default="cpu", help="torch device of the body model and the avatars (cpu, cuda)")
    args = parser.parse_args(argv)
    width, height = (int(v) for v in args.size.split("x"))
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    if args.threads > 0:
        torch.set_num_threads(args.threads)

    t0 = time.perf_counter()
    motion = tuple(str(DATA / m) for m in MOTION)
    if not all(Path(m).is_file() for m in motion):
        raise SystemExit(f"avatar bench: motion files {motion} not found (../shared/data beside the repository)")
    capture = make_scene(SceneConfig(people=2, cameras=5, frames=args.frames, width=width, height=height, mask_errors=False,
                                     motion=motion, seed=args.seed))
    scene_s = time.perf_counter() - t0
    body_model = load_body_model(device=args.device)
    config = AvatarTrainerConfig.preset(args.preset, time_limit_s=args.budget, seed=args.seed)
    trainer = AvatarTrainer(body_model, config)
    ids = sorted({p.track_id for p in capture.ground_truth[0].people})
    bodies0 = frame_bodies(body_model, capture.ground_truth[:1], ids, config.avatar.deformer.hip_angle,
                           device=args.device)[0]
    held = capture.frames[0][HELD_OUT]
    background = config.renderer.background
    checkpoints = sorted(float(c) for c in args.checkpoints.split(",") if float(c) <= args.budget)
    curve: list[dict] = []

    def score(step: int, seconds: float) -> None:
        if not checkpoints or seconds < checkpoints[0]:
            return
        while checkpoints and seconds >= checkpoints[0]:
            checkpoints.pop(0)
        rgb, alpha = render_camera(trainer.renderer, held.camera, [trainer.avatars[i] for i in ids], bodies0)
        s = score_view(rgb, alpha, held.image, held.mask, background)
        curve.append({"train_s": round(seconds, 1), "step": step, "psnr_db": round(s.psnr, 2),
                      "iou": round(s.iou, 3)})
        print(f"  {seconds:6.1f} s  step {step:5d}  held-out PSNR {s.psnr:5.2f} dB  IoU {s.iou:.3f}", flush=True)

    stats = trainer.fit(capture.frames, capture.ground_truth, cameras=list(TRAIN_CAMERAS), callback=score)
    avatars = [trainer.avatars[i] for i in ids]

    # Final scores on every frame of the held-out camera; render time with and without skipping.
    all_bodies = frame_bodies(body_model, capture.ground_truth, ids, config.avatar.deformer.hip_angle,
                              device=args.device)
    scores, times = [], []
    for f, frame in enumerate(capture.frames):
        start = time.perf_counter()
        rgb, alpha = render_camera(trainer.renderer, frame[HELD_OUT].camera, avatars, all_bodies[f])
        times.append(time.perf_counter() - start)
        scores.append(score_view(rgb, alpha, frame[HELD_OUT].image, frame[HELD_OUT].mask, background))
        if f == 0:
            panel = np.concatenate([rgb, masked_target(held.image, held.mask, background)], 1)
    no_skip = LayeredRenderer(replace(config.renderer, skip_empty=False))
    start = time.perf_counter()
    render_camera(no_skip, held.camera, avatars, all_bodies[0])
    no_skip_s = time.perf_counter() - start
    png = Path(args.out) / "avatar_heldout.png"
    write_png(png, panel)
    psnr = float(np.mean([s.psnr for s in scores]))
    iou = float(np.mean([s.iou for s in scores]))
    render_s = float(np.median(times))
    print(f"avatar bench: {stats.steps} steps in {stats.seconds:.1f} s training "
          f"({torch.get_num_threads()} threads); held-out {HELD_OUT} over {len(scores)} frames: "
          f"PSNR {psnr:.2f} dB (in the people's box), mask IoU {iou:.3f}")
    print(f"render {width}x{height}, 2 people: {render_s:.2f} s/image with occupancy skipping, {no_skip_s:.2f} s "
          f"without (x{no_skip_s / render_s:.2f})")
    print(f"held-out render | ground truth: {png.resolve()}")
    result = {
        "bench": "avatar", "preset": args.preset, "threads": torch.get_num_threads(), "frames": args.frames,
        "size": [width, height],
        "scene_s": round(scene_s, 1), "train_s": round(stats.seconds, 1), "steps": stats.steps,
        "psnr_db": round(psnr, 2), "iou": round(iou, 3), "render_s_per_image": round(render_s, 3),
        "render_s_no_skip": round(no_skip_s, 3), "skip_speedup": round(no_skip_s / render_s, 2),
        "curve": curve, "target_psnr_db": 25.0, "target_met": bool(psnr >= 25.0 and stats.seconds <= 120.5),
        "png": str(png),
    }
    print(json.dumps(result))
    return result


if __name__ == "__main__":
    main()
