"""The "real" detector noise stays calibrated on Shelf's OpenPose detections."""
import json

import numpy as np
import pytest

from avatarpose_core.shared_data import SHARED_DATA
from avatarpose_core.synth.calibrate_detector import STATS_FILE, TOLERANCES, capture_statistics, real_statistics
from avatarpose_core.synth.detector_stats import DetectionTally
from avatarpose_core.synth.scene import SceneConfig, make_scene


STORED = json.loads(STATS_FILE.read_text())["figures"]


def synthetic(body_model, motion, level):
    config = SceneConfig(cameras=4, frames=12, width=128, height=96, detector_noise=level, seed=0)
    return capture_statistics(make_scene(config, body_model=body_model, motion=motion))


def test_default_noise_matches_the_real_figures(body_model, long_pair_motion):
    stats = synthetic(body_model, long_pair_motion, "real")
    assert stats["joints"] > 1000
    off = {k: (STORED[k], stats[k]) for k, tol in TOLERANCES.items() if abs(STORED[k] - stats[k]) > tol}
    assert not off, f"synthetic vs real (Shelf) figures out of tolerance: {off}"


def test_clean_detector_is_far_from_real(body_model, long_pair_motion):
    stats = synthetic(body_model, long_pair_motion, "clean")
    assert stats["error_median"] < 1e-3 and stats["swap_rate"] == 0.0
    assert abs(stats["error_median"] - STORED["error_median"]) > TOLERANCES["error_median"]


@pytest.mark.skipif(not (SHARED_DATA / "shelf_4da").is_dir(), reason=f"{SHARED_DATA}/shelf_4da not present")
def test_stored_figures_are_those_of_the_real_data():
    real = real_statistics(SHARED_DATA)
    for key, value in STORED.items():
        assert real[key] == pytest.approx(value, rel=1e-9), key


def test_tally_counts_matches_swaps_misses_and_missed_people():
    gt = np.zeros((2, 12, 2))
    gt[:, :, 1] = np.linspace(0, 100, 12)  # 100 px tall people
    gt[1, :, 0] = 500.0
    valid = np.ones((2, 12), bool)
    cands = [np.array([[gt[0, k, 0] + 2.0, gt[0, k, 1], 0.9]]) for k in range(12)]
    cands[0] = np.zeros((0, 3))                      # joint 0 (RAnkle) missed
    cands[6] = np.array([[0.0, gt[0, 11, 1], 0.8]])  # RWrist candidate at the LWrist: swap for LWrist...
    cands[11] = np.array([[0.0, gt[0, 6, 1], 0.8], [300.0, 50.0, 0.3]])  # ...and vice versa; one spurious
    tally = DetectionTally()
    tally.add_view(gt, valid, cands)
    s = tally.summary()
    assert s["views_people"] == 2 and s["missed_person_rate"] == 0.5  # person 1 has no candidates
    assert s["joints"] == 12 and s["missed_joint_rate"] == pytest.approx(1 / 12)
    assert s["swap_rate"] == pytest.approx(2 / 12)
    assert s["error_median"] == pytest.approx(0.02)
    assert s["spurious_per_joint"] == pytest.approx(1 / 12) and s["score_spurious_mean"] == pytest.approx(0.3)
