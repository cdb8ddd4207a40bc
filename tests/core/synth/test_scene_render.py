"""Rendered scenes: masks, instance maps, depth and appearance agree with the geometry."""
import numpy as np
import pytest
import torch

from avatarpose_core.synth.raster import project_vertices, rasterize
from avatarpose_core.synth.errors import SynthError
from avatarpose_core.synth.scene import SceneConfig, make_scene
from avatarpose_core.synth.texture import SHIRT, SKIN, face_regions


@pytest.fixture(scope="module")
def capture(body_model, pair_motion):
    config = SceneConfig(cameras=3, frames=2, width=96, height=72, detector_noise="clean", image_noise=0.0, seed=3)
    return make_scene(config, body_model=body_model, motion=pair_motion)


def solo_silhouette(body_model, person, t, camera):
    """Silhouette of one person rendered alone, straight from the rasteriser."""
    with torch.no_grad():
        out = body_model(*(torch.tensor(np.array(a), dtype=torch.float32)[None] for a in
                           (person.betas, person.global_orient[t], person.body_pose[t], person.transl[t])))
    uv, z, ok = project_vertices(camera, out.vertices[0].numpy().astype(np.float64))
    return rasterize(uv, z, body_model.faces.numpy(), camera.width, camera.height, valid=ok)


def test_union_mask_is_the_union_of_instance_masks_and_of_solo_silhouettes(capture, body_model, pair_motion):
    for t, frame in enumerate(capture.frames):
        for name, view in frame.views.items():
            inst = capture.instance[t][name]
            assert view.mask.dtype == np.uint8 and set(np.unique(view.mask)) <= {0, 255}
            np.testing.assert_array_equal(view.mask == 255, inst >= 0)
            solos = [solo_silhouette(body_model, p, t, view.camera) for p in pair_motion.people]
            np.testing.assert_array_equal(inst >= 0, solos[0].covered | solos[1].covered)
            for k, solo in enumerate(solos):
                mine = inst == k
                assert mine.sum() > 30
                assert not (mine & ~solo.covered).any()
                # Where a person is seen, the depth is its own surface's depth.
                np.testing.assert_allclose(capture.depth[t][name][mine], solo.depth[mine], rtol=1e-6)
                # Pixels of k lost to the other person are where the other is nearer.
                lost = solo.covered & ~mine
                other = solos[1 - k]
                assert (other.depth[lost] <= solo.depth[lost] + 1e-6).all()


def test_background_is_behind_people_and_covers_the_image(capture):
    for t, frame in enumerate(capture.frames):
        for name in frame.views:
            depth = capture.depth[t][name]
            assert np.isfinite(depth).all()  # the room encloses every camera
            people = capture.instance[t][name] >= 0
            assert depth[people].max() < np.median(depth[~people])


def test_people_look_different_and_regions_follow_skinning(capture, body_model):
    t, name = 0, "cam0"
    image = capture.frames[t].views[name].image.astype(float)
    inst = capture.instance[t][name]
    colours = [image[inst == k].mean(0) for k in (0, 1)]
    assert np.abs(colours[0] - colours[1]).max() > 15
    weights = body_model.lbs_weights.numpy()
    faces = body_model.faces.numpy()
    zero = torch.zeros(1, 3)
    rest = body_model(torch.zeros(1, 10), zero, torch.zeros(1, 69), zero)
    region = face_regions(weights, faces, rest.vertices[0].numpy(), rest.joints[0].numpy(), short_sleeves=False)
    dominant = weights[faces].sum(1).argmax(1)
    assert (region[dominant == 9] == SHIRT).all() and (region[dominant == 22] == SKIN).all()


def test_same_seed_same_arrays_other_seed_other_cameras(body_model, pair_motion):
    config = SceneConfig(cameras=2, frames=1, width=64, height=48, seed=5)
    a = make_scene(config, body_model=body_model, motion=pair_motion)
    b = make_scene(config, body_model=body_model, motion=pair_motion)
    c = make_scene(SceneConfig(cameras=2, frames=1, width=64, height=48, seed=6), body_model=body_model,
                   motion=pair_motion)
    np.testing.assert_array_equal(a.frames[0].views["cam0"].image, b.frames[0].views["cam0"].image)
    np.testing.assert_array_equal(a.frames[0].views["cam1"].keypoints[0].points,
                                  b.frames[0].views["cam1"].keypoints[0].points)
    assert not np.allclose(a.cameras["cam0"].center, c.cameras["cam0"].center)


def test_cameras_are_realistic_and_see_everyone(capture):
    for cam in capture.cameras.values():
        centre = capture.ground_truth[0].people[0].joints[0]
        dist = np.linalg.norm((cam.center - centre)[:2])
        assert 2.5 < dist < 5.0 and 1.5 <= cam.center[2] <= 2.5
        for person in capture.ground_truth[0].people:
            assert cam.visible(person.joints).mean() > 0.9


def test_ground_truth_matches_motion(capture, pair_motion, body_model):
    gt = capture.ground_truth[1].people[1]
    np.testing.assert_allclose(gt.body_pose, pair_motion.people[1].body_pose[1])
    assert gt.joints.shape == (24, 3) and gt.body_model == body_model.model_id
    assert capture.gt_keypoints[1].shape == (2, 25, 3)


def test_bad_config_is_refused():
    with pytest.raises(SynthError, match="cameras"):
        SceneConfig(cameras=0).validate()
    with pytest.raises(SynthError, match="detector_noise"):
        SceneConfig(detector_noise="loud").validate()
    with pytest.raises(SynthError, match="not found"):
        from avatarpose_core.synth.scene import load_motion
        load_motion(SceneConfig(motion=("missing_a.bvh", "missing_b.bvh")), None)


def test_motion_at_another_rate_is_resampled(body_model, long_pair_motion):
    config = SceneConfig(cameras=1, frames=3, fps=15.0, width=48, height=32, detector_noise="clean")
    capture = make_scene(config, body_model=body_model, motion=long_pair_motion)  # a 30 fps motion
    stamps = [f.stamp_ns for f in capture.frames]
    assert np.diff(stamps).tolist() == [66_666_667, 66_666_666]
    # Frame 2 at 15 fps is frame 4 of the 30 fps motion.
    np.testing.assert_allclose(capture.ground_truth[2].people[0].body_pose,
                               long_pair_motion.people[0].body_pose[4], atol=1e-9)
