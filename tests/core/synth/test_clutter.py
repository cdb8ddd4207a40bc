"""The clutter model: phantom people appear as the calibration says, and the initialiser does not track them."""
import dataclasses

import numpy as np

from avatarpose_core.init.initialiser import InitConfig, Initialiser
from avatarpose_core.synth.clutter import plan_phantoms
from avatarpose_core.synth.detector import DetectorNoise
from avatarpose_core.synth.scene import SceneConfig, make_scene


def test_phantoms_follow_the_configured_rate_views_and_life():
    noise = DetectorNoise.level("real")
    phantoms = plan_phantoms(noise, 400, 4, 2, np.random.default_rng(0))
    per_view_frame = sum(len(p.views) * p.length for p in phantoms if p.start < 400) / (400 * 4)
    assert abs(per_view_frame / 2 - noise.clutter_rate) < 0.15 * noise.clutter_rate
    two = np.mean([len(p.views) == 2 for p in phantoms])
    assert abs(two - noise.clutter_ghost_share) < 0.1
    lengths = [p.length for p in phantoms if p.start > 0]     # (those running at frame 0 are cut short)
    assert min(lengths) >= 0.5 * noise.clutter_frames - 1 and max(lengths) <= 1.5 * noise.clutter_frames + 1
    assert plan_phantoms(DetectorNoise.level("clean"), 400, 4, 2, np.random.default_rng(0)) == []


def test_initialiser_keeps_exactly_the_true_people_under_clutter(body_model, long_pair_motion):
    heavy = dataclasses.replace(DetectorNoise.level("real"), clutter_rate=2 * DetectorNoise.level("real").clutter_rate)
    config = SceneConfig(cameras=4, frames=12, width=128, height=96, detector_noise=heavy, seed=0)
    capture = make_scene(config, body_model=body_model, motion=long_pair_motion)
    owners = [o for frame in capture.detection_owner for view in frame.values() for o in view]
    assert owners.count(-1) > len(capture.frames) * 4            # more than one phantom per view and frame
    out = Initialiser(capture.cameras, InitConfig(fit_smpl=False), body_model=body_model).process_window(
        capture.frames)
    ids = {p.track_id for pf in out for p in pf.people}
    assert len(ids) == 2, ids
    for pf, gt in zip(out, capture.gt_keypoints):
        for p in pf.people:                                         # every output is one of the true people
            assert np.nanmean(np.linalg.norm(p.joints[None] - gt, axis=-1), axis=-1).min() < 0.15
