"""Command line: render a synthetic close-interaction capture to a folder and/or a rosbag2 bag.

    python -m avatarpose_core.synth --motion A.bvh B.bvh --cameras 4 --frames 16 --bag out/bag
    python -m avatarpose_core.synth --motion NAME --people 2 --out out/folder
"""
from __future__ import annotations

import argparse
import logging
import signal
import sys
import time
from pathlib import Path

from avatarpose_core.synth.detector import LEVELS
from avatarpose_core.synth.motion import PROCEDURAL_MOTIONS
from avatarpose_core.synth.errors import SynthError
from avatarpose_core.synth.scene import SKELETONS, SceneConfig

log = logging.getLogger("avatarpose_core.synth")


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"size must be WxH, e.g. 256x192, got {text!r}") from None
    if w < 16 or h < 16:
        raise argparse.ArgumentTypeError(f"size {text} too small (min 16x16)")
    return w, h


def build_parser() -> argparse.ArgumentParser:
    d = SceneConfig()
    p = argparse.ArgumentParser(
        prog="python -m avatarpose_core.synth", formatter_class=argparse.ArgumentDefaultsHelpFormatter,
        description="Render a synthetic multi-camera capture of people in close interaction: RGB images, "
                    "union masks, detector-like 2D keypoints, calibration and SMPL ground truth.")
    p.add_argument("--motion", nargs="+", default=list(d.motion), metavar="M",
                   help="BVH files, one per person (e.g. CMU 18_01.bvh 19_01.bvh), or one procedural motion name"
                        f" ({', '.join(PROCEDURAL_MOTIONS)})")
    p.add_argument("--people", type=int, default=d.people, help="people (procedural motions only)")
    p.add_argument("--cameras", type=int, default=d.cameras, help="cameras on the ring")
    p.add_argument("--frames", type=int, default=d.frames, help="frames to render")
    p.add_argument("--fps", type=float, default=d.fps, help="frame rate of the capture")
    p.add_argument("--start", type=float, default=None,
                   help="start time in the motion, seconds (None: the window is centred on the closest contact)")
    p.add_argument("--size", type=_size, default=f"{d.width}x{d.height}", metavar="WxH", help="image size")
    p.add_argument("--skeleton", choices=SKELETONS, default=d.skeleton, help="keypoint format of the detector")
    p.add_argument("--detector-noise", choices=sorted(LEVELS), default=d.detector_noise,
                   help="detector model: 'real' is calibrated on Shelf's OpenPose detections, 'clean' is exact")
    p.add_argument("--mask-errors", action="store_true", help="degrade masks (boundary jitter, holes, blobs)")
    p.add_argument("--distortion", action="store_true", help="give the cameras lens distortion")
    p.add_argument("--image-noise", type=float, default=d.image_noise, help="sensor noise std, 8-bit levels")
    p.add_argument("--clothing", type=float, default=d.clothing, metavar="METRES",
                   help="amplitude of loose clothing over the body (e.g. 0.03); 0 renders the bare body model")
    p.add_argument("--subdivide", action="store_true", help="render the people's meshes midpoint-subdivided")
    p.add_argument("--seed", type=int, default=d.seed, help="seed of everything random")
    p.add_argument("--out", type=Path, help="write a folder (images, masks, calibration, keypoints, ground truth)")
    p.add_argument("--bag", type=Path, help="write a rosbag2 MCAP bag")
    p.add_argument("--storage", choices=("mcap", "sqlite3"), default="mcap", help="bag storage")
    return p


def _interrupt(signum, _frame) -> None:
    """`kill` (SIGTERM) unwinds as Ctrl-C does, so partial outputs are finished or removed, never left behind."""
    raise KeyboardInterrupt(f"signal {signum}")


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    signal.signal(signal.SIGTERM, _interrupt)
    signal.signal(signal.SIGINT, signal.default_int_handler)  # Ctrl-C works even where SIGINT came ignored
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    if args.out is None and args.bag is None:
        print("error: give --out DIR and/or --bag PATH", file=sys.stderr)
        return 2
    for target in (args.out, args.bag):
        if target is not None and target.exists():
            print(f"error: {target} exists already; not overwriting it", file=sys.stderr)
            return 2
    if len(args.motion) > 1 and args.people != SceneConfig().people:
        print(f"warning: --people {args.people} is ignored: a BVH pair gives {len(args.motion)} people",
              file=sys.stderr)
    from avatarpose_core.synth.export import write_bag, write_folder
    from avatarpose_core.synth.scene import make_scene

    config = SceneConfig(
        people=args.people, cameras=args.cameras, frames=args.frames, fps=args.fps, width=args.size[0],
        height=args.size[1], motion=tuple(args.motion), start=args.start, distortion=args.distortion,
        detector_noise=args.detector_noise, skeleton=args.skeleton, mask_errors=args.mask_errors,
        image_noise=args.image_noise, clothing=args.clothing, subdivide=args.subdivide, seed=args.seed)
    t0 = time.perf_counter()
    try:
        capture = make_scene(config, progress=True)
        t_render = time.perf_counter() - t0
        if args.out is not None:
            log.info("wrote %s", write_folder(capture, args.out))
        if args.bag is not None:
            log.info("wrote %s", write_bag(capture, args.bag, storage=args.storage))
    except (SynthError, ValueError, FileNotFoundError) as exc:  # MotionError is a ValueError too
        print(f"error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        done = [str(p) for p in (args.out, args.bag) if p is not None and p.exists()]
        print(f"interrupted; {'finished before it: ' + ', '.join(done) if done else 'nothing written'}",
              file=sys.stderr)
        return 130
    total = time.perf_counter() - t0
    print(f"{capture.motion_name}: {len(capture.ground_truth[0].people)} people, {len(capture.cameras)} cameras, "
          f"{len(capture.frames)} frames at {config.width}x{config.height}: render {t_render:.1f} s, "
          f"total {total:.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
