"""The detector model: exact when clean; occlusion, swaps, misses and noise behave as configured."""
import dataclasses

import numpy as np
import pytest

from avatarpose_core.cameras import Camera
from avatarpose_core.cameras.rig import look_at_rotation, pinhole_intrinsics
from avatarpose_core.synth.detector import DetectorNoise, detect, limb_groups, mirror_permutation, person_heights
from avatarpose_core.synth.scene import SceneConfig, make_scene


def camera_at(position, width=128, height=96):
    position = np.asarray(position, float)
    R = look_at_rotation(position, np.array([0.0, 0.0, 1.0]))
    return Camera("cam0", pinhole_intrinsics(width, height, 60.0), np.zeros(5), R, -R @ position, width, height)


@pytest.fixture(scope="module")
def clean(body_model, pair_motion):
    config = SceneConfig(cameras=3, frames=2, width=128, height=96, detector_noise="clean", image_noise=0.0,
                         distortion=True, seed=1)
    return make_scene(config, body_model=body_model, motion=pair_motion)


@pytest.mark.parametrize("skeleton", ["body25", "coco17"])
def test_clean_detector_gives_the_projected_keypoints(body_model, pair_motion, skeleton):
    config = SceneConfig(cameras=2, frames=2, width=128, height=96, detector_noise="clean", distortion=True,
                         skeleton=skeleton, seed=1)
    capture = make_scene(config, body_model=body_model, motion=pair_motion)
    for t, frame in enumerate(capture.frames):
        for name, view in frame.views.items():
            assert view.camera.has_distortion
            assert [kp.person_id for kp in view.keypoints] == [-1, -1]  # identities are not detected
            by_person = capture.detections_by_person(t, name)
            assert sorted(by_person) == [0, 1]
            for person, kp in by_person.items():
                assert kp.skeleton == skeleton
                gt = capture.gt_keypoints[t][person]
                inside = view.camera.visible(gt)
                np.testing.assert_allclose(kp.points[inside], view.camera.project(gt)[inside], atol=1e-3)
                np.testing.assert_array_equal(kp.scores[inside], 1.0)
                assert np.isnan(kp.points[~inside]).all() and (kp.scores[~inside] == 0).all()


def scene_behind(body_model, pair_motion, noise, seed=0):
    """Person 1 (at y = -0.35) stands between the camera (on the -y axis) and person 0."""
    config = SceneConfig(cameras=1, frames=1, width=128, height=96, detector_noise=noise, image_noise=0.0, seed=seed)
    cam = camera_at([0.0, -3.5, 1.3])
    return make_scene(config, body_model=body_model, motion=pair_motion, cameras={"cam0": cam})


def occluded_joints(capture):
    """(J,) bool: joints of person 0 whose pixel shows person 1 in front."""
    view = capture.frames[0].views["cam0"]
    cam = view.camera
    gt = capture.gt_keypoints[0][0]
    uv = np.rint(cam.project(gt)).astype(int)
    inst = capture.instance[0]["cam0"][uv[:, 1], uv[:, 0]]
    depth = capture.depth[0]["cam0"][uv[:, 1], uv[:, 0]]
    return (inst == 1) & (depth < cam.depth(gt))


def test_joints_hidden_by_the_other_person_are_dropped_or_snapped(body_model, pair_motion):
    base = DetectorNoise()
    dropped = scene_behind(body_model, pair_motion, dataclasses.replace(base, occluded_drop=1.0))
    hidden = occluded_joints(dropped)
    assert 3 <= hidden.sum() < 25  # the nearer person hides part of the farther one
    kp = dropped.detections_by_person(0, "cam0")
    assert (kp[0].scores[hidden] == 0).all() and (kp[0].scores[~hidden] > 0).all()
    assert (kp[1].scores > 0).all()

    snapped = scene_behind(body_model, pair_motion, dataclasses.replace(base, occluded_snap=1.0))
    cam = snapped.frames[0].views["cam0"].camera
    kp0 = snapped.detections_by_person(0, "cam0")[0]
    other = cam.project(snapped.gt_keypoints[0][1])
    mirror = mirror_permutation("body25")
    for j in np.flatnonzero(hidden):
        d = min(np.linalg.norm(kp0.points[j] - other[j]), np.linalg.norm(kp0.points[j] - other[mirror[j]]))
        assert d < 1e-3


def test_limb_swaps_exchange_left_and_right(body_model, pair_motion):
    capture = scene_behind(body_model, pair_motion, DetectorNoise(swap_limb=1.0))
    cam = capture.frames[0].views["cam0"].camera
    for person, kp in capture.detections_by_person(0, "cam0").items():
        uv = cam.project(capture.gt_keypoints[0][person])
        mirror = mirror_permutation("body25")
        for left in limb_groups("body25"):
            np.testing.assert_allclose(kp.points[left], uv[mirror[left]], atol=1e-3)


def test_missed_people(body_model, pair_motion):
    gone = scene_behind(body_model, pair_motion, DetectorNoise(miss_person=1.0))
    assert gone.frames[0].views["cam0"].keypoints == []


def test_pixel_noise_scales_with_person_height(clean):
    rng = np.random.default_rng(0)
    noise = DetectorNoise(pixel_sigma=0.02)
    errors = []
    for t, frame in enumerate(clean.frames):
        for name, view in frame.views.items():
            gt = clean.gt_keypoints[t]
            uv = np.stack([view.camera.project(p) for p in gt])
            heights = person_heights(uv, "body25")
            render = type("R", (), {"instance": clean.instance[t][name], "depth": clean.depth[t][name]})
            for _ in range(20):
                for kp in detect(view.camera, gt, render, "body25", noise, rng):
                    ok = kp.scores > 0
                    errors.append(((kp.points - uv[kp.person_id])[ok] / heights[kp.person_id]).reshape(-1))
    e = np.concatenate(errors)
    assert len(e) > 3000
    assert abs(e.std() - 0.02) < 0.002 and abs(e.mean()) < 0.002


def test_the_detector_gives_occluded_joints_lower_confidences(body_model, pair_motion):
    """The detector itself, on a view where person 1 hides part of person 0: with the "real" confidences
    (and nothing dropped, snapped, missed or swapped, so every joint keeps a score), the hidden joints of
    person 0 score lower than its visible ones, and lower than person 1's, over 200 draws."""
    capture = scene_behind(body_model, pair_motion, "clean")
    hidden = occluded_joints(capture)
    assert 3 <= hidden.sum() < 25
    real = DetectorNoise.level("real")
    noise = DetectorNoise(score_visible=real.score_visible, score_occluded=real.score_occluded,
                          self_occlusion_margin=1e9)  # only occlusion by the other person counts here
    view = capture.frames[0].views["cam0"]
    render = type("R", (), {"instance": capture.instance[0]["cam0"], "depth": capture.depth[0]["cam0"]})
    rng = np.random.default_rng(0)
    scores = {0: [], 1: []}
    for _ in range(200):
        for kp in detect(view.camera, capture.gt_keypoints[0], render, "body25", noise, rng):
            scores[kp.person_id].append(kp.scores)
    s0, s1 = np.array(scores[0]), np.array(scores[1])
    assert s0.shape == (200, 25) and s1.shape == (200, 25) and (s0 > 0).all()
    assert s0[:, hidden].mean() < s0[:, ~hidden].mean() - 0.2
    assert s0[:, hidden].mean() < s1.mean() - 0.2
    assert abs(s0[:, ~hidden].mean() - s1.mean()) < 0.05   # visible joints: the same distribution


def test_unknown_level_is_refused():
    with pytest.raises(ValueError, match="unknown detector noise level"):
        DetectorNoise.level("perfect")


def test_distorted_cameras_still_see_a_closed_room(clean):
    for t in range(len(clean.frames)):
        for name, cam in clean.cameras.items():
            assert cam.dist[0] < -0.04
            assert np.isfinite(clean.depth[t][name]).all()
