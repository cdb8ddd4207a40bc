"""Calibrate the detector model on real data: Shelf's OpenPose BODY25 detections vs its ground truth.

    python -m avatarpose_core.synth.calibrate_detector [--data ../shared/data] [--write]

Projects the Shelf ground truth (frames 300-600, 4 actors) into its 5 views, measures the real
detections against it (detector_stats), does the same for a synthetic scene rendered with the default
("real") detector noise, and prints both side by side, JSON on the last line. `--write` stores the real
figures in synth/data/shelf_detector_stats.json, which the tests compare the synthetic default against.

Shelf's "spurious" candidates are mostly people its ground truth does not annotate: whole skeletons near
the annotated people. The clutter model (synth/clutter.py: phantom people, some seen by two views) is
fitted to their rate per annotated joint, their joint types per view and their scores; their distance to
the annotated people is reported beside but not held to (Shelf's cameras see a whole room, the synthetic
ring frames the people closely, so far phantoms leave its images).

Known bias of the comparison: Shelf's hand-annotated hips and shoulders sit elsewhere than OpenPose's
(and than our body model's regressors), so part of the real "pixel error" is convention, not noise; the
median is used because outliers from the shelf occluder would otherwise dominate.
"""
from __future__ import annotations

import argparse
import json
import logging
import time
from pathlib import Path

import numpy as np

from avatarpose_core.cameras import read_4da_calibration
from avatarpose_core.shared_data import SHARED_DATA, read_arrays
from avatarpose_core.synth.detector_stats import LIMB_JOINTS, DetectionTally, candidates_from_people, limb_indices
from avatarpose_core.synth.errors import SynthError

log = logging.getLogger(__name__)

DEFAULT_DATA = SHARED_DATA
STATS_FILE = Path(__file__).resolve().parent / "data" / "shelf_detector_stats.json"
#: Figures compared, and the tolerance (absolute) within which the synthetic default must stay.
TOLERANCES = {
    "error_median": 0.006,
    "error_p90": 0.012,
    "missed_joint_rate": 0.06,
    "swap_rate": 0.03,
    "missed_person_rate": 0.08,
    "score_matched_mean": 0.08,
    "spurious_per_joint": 0.2,
    "spurious_joint_types": 2.5,
    "score_spurious_mean": 0.08,
}


def real_statistics(data_dir: Path = DEFAULT_DATA) -> dict[str, float]:
    """Detection statistics of the real Shelf OpenPose detections (detector_stats.DetectionTally)."""
    from avatarpose_core.init.openpose import read_detections

    root = Path(data_dir) / "shelf_4da"
    gt_file = root / "shelf_gt_frames300_600_mm.npz"
    if not gt_file.exists():
        raise SynthError(f"{gt_file}: Shelf ground truth not found")
    gt = read_arrays(gt_file, ("gt",))["gt"] / 1000.0  # (4 actors, F, 14, 3) metres, NaN where absent
    cameras = read_4da_calibration(root / "shelf" / "calibration.json")
    tally = DetectionTally()
    body25 = limb_indices("body25")
    for name, camera in sorted(cameras.items()):
        path = root / "shelf" / "detection" / f"{name}.txt"
        frames = read_detections(path, camera.width, camera.height)
        if len(frames) != gt.shape[1]:
            raise SynthError(f"{path}: {len(frames)} frames, ground truth has {gt.shape[1]}")
        for f, det in enumerate(frames):
            present = np.isfinite(gt[:, f, :12]).all(axis=(1, 2))
            joints = gt[present, f, :12]  # (P, 12, 3) LIMB_JOINTS order
            flat = joints.reshape(-1, 3)
            uv = camera.project(flat).reshape(-1, 12, 2) if len(flat) else np.zeros((0, 12, 2))
            valid = camera.visible(flat).reshape(-1, 12) if len(flat) else np.zeros((0, 12), bool)
            tally.add_view(uv, valid, [det.candidates[j] for j in body25])
    return tally.summary()


def synthetic_statistics(motion: tuple[str, ...], level: str = "real", frames: int = 32, seed: int = 0
                         ) -> dict[str, float]:
    """The same statistics for a synthetic scene of `motion` (SceneConfig.motion) with a noise level."""
    from avatarpose_core.synth.scene import SceneConfig, make_scene

    config = SceneConfig(frames=frames, seed=seed, detector_noise=level, skeleton="body25", motion=tuple(motion))
    return capture_statistics(make_scene(config))


def capture_statistics(capture) -> dict[str, float]:
    """Detection statistics of a SynthCapture's keypoints against its projected ground-truth keypoints."""
    tally = DetectionTally()
    idx = limb_indices(capture.skeleton)
    for f, frame in enumerate(capture.frames):
        gt = capture.gt_keypoints[f][:, idx]  # (P, 12, 3)
        flat = gt.reshape(-1, 3)
        for name, view in frame.views.items():
            cam = view.camera
            uv = cam.project(flat).reshape(-1, 12, 2)
            valid = cam.visible(flat).reshape(-1, 12)
            people = [kp.as_array() for kp in view.keypoints]
            tally.add_view(uv, valid, candidates_from_people(people, capture.skeleton))
    return tally.summary()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--data", type=Path, default=DEFAULT_DATA, help="shared data folder (default %(default)s)")
    parser.add_argument("--frames", type=int, default=32, help="synthetic frames (default %(default)s)")
    parser.add_argument("--motion", nargs="+", default=None,
                        help="synthetic motion (default: the CMU handshake 18_01 + 19_01 from --data)")
    parser.add_argument("--seed", type=int, default=0, help="synthetic scene seed (default %(default)s)")
    parser.add_argument("--write", action="store_true", help=f"store the real figures in {STATS_FILE.name}")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    t0 = time.perf_counter()
    real = real_statistics(args.data)
    t_real = time.perf_counter() - t0
    motion = args.motion or [str(args.data / "cmu_interaction" / f"{take}.bvh") for take in ("18_01", "19_01")]
    synth = synthetic_statistics(tuple(motion), "real", frames=args.frames, seed=args.seed)
    t_synth = time.perf_counter() - t0 - t_real
    print(f"{'figure':24s} {'real (Shelf)':>14s} {'synthetic':>14s}   joints: {', '.join(LIMB_JOINTS)}")
    for key in real:
        mark = ""
        if key in TOLERANCES:
            mark = "ok" if abs(real[key] - synth[key]) <= TOLERANCES[key] else f"OFF (tol {TOLERANCES[key]})"
        print(f"{key:24s} {real[key]:14.4f} {synth[key]:14.4f}   {mark}")
    print(f"time: real {t_real:.1f} s, synthetic {t_synth:.1f} s")
    if args.write:
        STATS_FILE.parent.mkdir(parents=True, exist_ok=True)
        STATS_FILE.write_text(json.dumps({"source": "shelf_4da OpenPose BODY25, frames 300-600, 5 views",
                                          "figures": real}, indent=2) + "\n")
        log.info("wrote %s", STATS_FILE)
    print(json.dumps({"real": real, "synthetic": synth}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
