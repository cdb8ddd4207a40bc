"""Figures of the motion half of the synthetic captures, per CMU take and per procedural motion.

    python -m avatarpose_core.synth.motion_report [--data DIR] [--frames 16] [--fps 30] [--seed 0]

Per take: retargeting error (mean joint distance, mm, vs the BVH rebuilt with the body's bone
lengths; after rotation transfer alone and after refinement), right-hand distance at the contact,
floor contact, interpenetration before/after separation; per procedural motion: interpenetration and
the pair's largest surface gap over the frames; and the seconds each took. JSON on the last line.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import time
from pathlib import Path

import numpy as np

from ..body import load_body_model
from ..shared_data import SHARED_DATA
from .motion import PROCEDURAL_MOTIONS, load_bvh_motion, procedural_motion
from .retarget import motion_joints

log = logging.getLogger(__name__)
TAKES = (("18_01", "19_01"), ("20_11", "21_11"), ("22_01", "23_01"))
DEFAULT_DATA = SHARED_DATA / "cmu_interaction"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--data", type=Path, default=DEFAULT_DATA, help="folder of the CMU BVH takes")
    parser.add_argument("--frames", type=int, default=16)
    parser.add_argument("--fps", type=float, default=30.0)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    model = load_body_model()
    result: dict = {"takes": {}, "procedural": {}}
    for a, b in TAKES:
        paths = [args.data / f"{a}.bvh", args.data / f"{b}.bvh"]
        if not all(p.is_file() for p in paths):
            log.warning("skipping %s+%s: not found in %s", a, b, args.data)
            continue
        start = time.perf_counter()
        motion = load_bvh_motion(paths, fps=args.fps, frames=args.frames, seed=args.seed, body_model=model)
        seconds = time.perf_counter() - start
        joints = motion_joints(motion, model)
        hands = np.linalg.norm(joints[0][:, 20:24, None] - joints[1][:, None, 20:24], axis=-1).min(axis=(1, 2))
        row = {k: round(v, 4) for k, v in motion.info.items()}
        row.update(closest_hands_m=round(float(hands.min()), 4), seconds=round(seconds, 2))
        result["takes"][motion.name] = row
        log.info("%-12s retarget %.1f mm (transfer alone %.1f), hands %.0f mm apart at closest, "
                 "interpenetration %.1f mm (before separation %.1f), %.1f s", motion.name,
                 row["retarget_error_mm"], row["retarget_error_mm_transfer"], 1000 * row["closest_hands_m"],
                 1000 * row["penetration_max_m"], 1000 * row["penetration_max_m_before"], seconds)
    for name in PROCEDURAL_MOTIONS:
        for people in (2, 4):
            start = time.perf_counter()
            motion = procedural_motion(name, people=people, frames=args.frames, fps=args.fps, seed=args.seed,
                                       body_model=model)
            seconds = time.perf_counter() - start
            row = {k: round(v, 4) for k, v in motion.info.items()}
            row["seconds"] = round(seconds, 2)
            result["procedural"][f"{name}/{people}"] = row
            log.info("%-22s interpenetration %.1f mm (before separation %.1f), pair gap <= %.1f mm, %.1f s",
                     f"{name} ({people} people)", 1000 * row["penetration_max_m"],
                     1000 * row["penetration_max_m_before"], 1000 * row["contact_gap_max_m"], seconds)
    sys.stdout.write(json.dumps(result) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
