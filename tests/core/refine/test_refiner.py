"""The Refiner on tiny synthetic captures: a wrong elbow is corrected, bodies pushed into each other come
apart, people it cannot refine pass through, avatars are kept by track id, runs repeat exactly."""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from avatarpose_core.body import load_body_model
from avatarpose_core.metrics import people_shared_volume
from avatarpose_core.people import PeopleFrame, PersonPose
from avatarpose_core.refine import RefineConfig, RefineError, Refiner
from avatarpose_core.synth.scene import SceneConfig, make_scene

LEFT_ELBOW = 18


@pytest.fixture(scope="module")
def model():
    return load_body_model()


@pytest.fixture(scope="module")
def capture(model):
    torch.set_num_threads(1)
    return make_scene(SceneConfig(people=2, cameras=4, frames=3, width=160, height=120, motion=("hug",),
                                  detector_noise="clean", image_noise=0.0, seed=1), body_model=model)


def _with(person: PersonPose, **changes) -> PersonPose:
    fields = dict(track_id=person.track_id, betas=person.betas, global_orient=person.global_orient,
                  body_pose=person.body_pose, transl=person.transl, joints=person.joints,
                  joint_set=person.joint_set, confidence=person.confidence, body_model=person.body_model)
    return PersonPose(**{**fields, **changes})


def _elbow_error_deg(pose: np.ndarray, truth: np.ndarray) -> float:
    s = slice(3 * (LEFT_ELBOW - 1), 3 * LEFT_ELBOW)
    return float(np.rad2deg((Rotation.from_rotvec(pose[s]) * Rotation.from_rotvec(truth[s]).inv()).magnitude()))


def test_a_wrong_elbow_ends_within_5_degrees_of_the_truth(capture, model):
    def wrong(frame: PeopleFrame) -> PeopleFrame:
        people = []
        for p in frame.people:
            pose = p.body_pose.copy()
            if p.track_id == 0:
                pose[3 * (LEFT_ELBOW - 1) + 1] -= np.deg2rad(20.0)   # bent 20 degrees further
            people.append(_with(p, body_pose=pose))
        return PeopleFrame(frame.index, frame.stamp_ns, people)

    init = [wrong(f) for f in capture.ground_truth]
    before = [_elbow_error_deg(i.get(0).body_pose, g.get(0).body_pose) for i, g in zip(init, capture.ground_truth)]
    # clean detections: the reprojection term may pull hard, and the MLP's output moves fast enough
    preview = RefineConfig.preset("preview")
    config = replace(preview, losses=replace(preview.losses, keypoints=300.0, pose_reg=0.01, rgb=0.0, silhouette=0.0),
                     pose=replace(preview.pose, iterations=100, mlp_scale=10.0))
    result = Refiner(model, config).refine(capture.frames, init, progress=False)
    after = [_elbow_error_deg(r.get(0).body_pose, g.get(0).body_pose)
             for r, g in zip(result.people, capture.ground_truth)]
    assert min(before) > 19.0
    assert max(after) < 5.0, after


def test_bodies_pushed_3cm_into_each_other_end_with_less_shared_volume(capture, model):
    centre = np.mean([p.transl for p in capture.ground_truth[0].people], axis=0)

    def pushed(frame: PeopleFrame) -> PeopleFrame:
        people = []
        for p in frame.people:
            towards = centre - p.transl
            towards[2] = 0.0
            people.append(_with(p, transl=p.transl + 0.03 * towards / np.linalg.norm(towards)))
        return PeopleFrame(frame.index, frame.stamp_ns, people)

    init = [pushed(f) for f in capture.ground_truth]
    result = Refiner(model, RefineConfig.preset("preview")).refine(capture.frames, init, progress=False)
    before, after = people_shared_volume(model, init), people_shared_volume(model, result.people)
    truth = people_shared_volume(model, capture.ground_truth)
    assert before > truth + 20.0          # pushing 3 cm in adds tens of cm^3
    assert after < before - 0.5 * (before - truth), (truth, before, after)


def test_people_it_cannot_refine_pass_through_and_avatars_are_kept(capture, model):
    init = [PeopleFrame(f.index, f.stamp_ns, list(f.people)) for f in capture.ground_truth]
    stranger = _with(init[0].people[0], track_id=7)
    init[0] = PeopleFrame(init[0].index, init[0].stamp_ns, init[0].people + [stranger])   # in 1 of 3 frames
    config = RefineConfig.preset("preview", pose=replace(RefineConfig.preset("preview").pose, iterations=5))
    refiner = Refiner(model, config)
    first = refiner.refine(capture.frames, init, progress=False)
    assert first.stats.refined == [0, 1] and 7 in first.stats.skipped
    assert first.people[0].get(7).body_pose is stranger.body_pose          # passed through untouched
    assert [f.index for f in first.people] == [f.index for f in capture.frames]
    assert sorted(first.avatars) == [0, 1]
    kept = dict(first.avatars)
    second = refiner.refine(capture.frames, init, avatars=kept, progress=False)
    assert all(second.avatars[t] is first.avatars[t] for t in (0, 1))    # warm-started, not relearned
    assert second.stats.blocks[0].kind == "avatar"
    with pytest.raises(RefineError, match="frames but"):
        refiner.refine(capture.frames[:2], init, progress=False)


def test_the_same_seed_gives_the_same_poses(capture, model):
    """The fields' MLP initialisers draw from torch's global RNG: the Refiner seeds it (and restores it)."""
    config = RefineConfig.preset("preview", pose=replace(RefineConfig.preset("preview").pose, iterations=5))
    runs = [Refiner(model, config).refine(capture.frames, capture.ground_truth, progress=False) for _ in range(2)]
    for a, b in zip(*(r.people for r in runs)):
        for p, q in zip(a.people, b.people):
            assert np.array_equal(p.body_pose, q.body_pose) and np.array_equal(p.transl, q.transl)
    torch.manual_seed(123)
    expected = torch.rand(1)
    torch.manual_seed(123)
    Refiner(model, config).refine(capture.frames[:1], capture.ground_truth[:1], progress=False)
    assert torch.equal(torch.rand(1), expected)          # the caller's RNG stream is left as it was


@pytest.mark.parametrize("term", ["rgb", "silhouette"])
def test_colour_and_silhouette_pull_a_shifted_person_back(capture, model, term):
    """Avatars learned on the true poses; person 0 shifted 3 cm: the term's gradient w.r.t. the shift
    points back (over every mask and edge pixel of frame 0's views, so the direction is not noise)."""
    from avatarpose_core.avatar.views import build_views
    from avatarpose_core.refine.parameters import PoseParameters
    from avatarpose_core.refine.pose_stage import PoseStage, posed_frame
    from avatarpose_core.refine.rays import pose_views

    config = RefineConfig.preset("preview")
    refiner = Refiner(model, config)
    avatars: dict = {}
    refiner._avatar_block(avatars, capture.frames, capture.ground_truth, [0, 1], 0, False)
    params = PoseParameters(*refiner._initial_tensors(capture.ground_truth, [0, 1]), config.pose)
    shift = torch.tensor([0.03, -0.02, 0.0])
    with torch.no_grad():
        params.transl_delta[0, 0] = shift
    stage = PoseStage(model, refiner.renderer, replace(config, losses=replace(
        config.losses, rgb=10.0 if term == "rgb" else 0.0, silhouette=1.0 if term == "silhouette" else 0.0)))
    views = [pv for pv in pose_views(build_views(capture.frames[:1]), 4)]
    poses = params()
    bodies = posed_frame(model, poses, 0, avatars[0].deformer.config.hip_angle)
    total = 0.0
    for pv in views:
        all_rays = replace(config.rays, rays_per_view=4 * (pv.inside.numel() + pv.edge.numel()))
        stage.config = replace(stage.config, rays=all_rays)
        total = total + stage.image_terms(pv, [avatars[0], avatars[1]], bodies, False,
                                          torch.Generator().manual_seed(0))[term]
    total.backward()
    grad = params.transl_delta.grad[0, 0]
    assert float(grad @ shift) > 0          # descending moves person 0 back towards the truth
