"""Initialiser: windows of MultiViewFrames -> tracked PeopleFrames; bad input handled clearly."""
from dataclasses import replace

import numpy as np
import pytest
import torch

from avatarpose_core.capture import MultiViewFrame, PersonKeypoints2D, ViewFrame
from avatarpose_core.init.errors import InitError
from avatarpose_core.init.initialiser import InitConfig, Initialiser
from avatarpose_core.init.sequence import TemporalConfig
from avatarpose_core.init.smpl_fit import SMPLFitConfig
from avatarpose_core.init.tracking import TrackerConfig

from .rig import body25, observe, ring, smpl_people


def make_frame(cams, index, people, drop=(), extra=None):
    """A MultiViewFrame of `people` (list of (25, 3) joints) seen by every camera not in `drop`."""
    views = {}
    for cam in cams:
        if cam.name in drop:
            continue
        kps = [PersonKeypoints2D.from_array(observe(cam, X).astype(np.float32), "body25") for X in people]
        if extra is not None and cam.name in extra:
            kps.append(extra[cam.name])
        views[cam.name] = ViewFrame(camera=cam, keypoints=kps)
    return MultiViewFrame(index=index, stamp_ns=index * 40_000_000, views=views)


def walkers(f):
    return [body25((-0.8 + 0.02 * f, 0.0), 0.0), body25((0.8, 0.3 - 0.02 * f), np.pi)]



def test_windows_keep_track_ids_and_shapes(model):
    cams = ring(4)
    _, truth = smpl_people(model, P=2, F=8)                  # (2, 8, 25, 3) body model keypoints
    config = InitConfig(temporal=TemporalConfig(sigma=0.0), output_joints="skeleton")  # exact 2D: no smoothing
    init = Initialiser({c.name: c for c in cams}, config, body_model=model)
    frames = [make_frame(cams, f, list(truth[:, f])) for f in range(8)]
    first, second = init.process_window(frames[:4]), init.process_window(frames[4:])
    assert [len(p) for p in first + second] == [2] * 8
    assert len({tuple(sorted(p.track_ids)) for p in first + second}) == 1
    for pf in first + second:
        for person in pf.people:
            assert person.joint_set == "body25" and person.body_model == model.model_id
            err = min(np.linalg.norm(person.joints - X, axis=1).mean() for X in truth[:, pf.index])
            assert err < 0.015, err
    a = first[0].people[0]
    np.testing.assert_array_equal(a.betas, second[-1].get(a.track_id).betas)   # shape kept across windows
    assert first[1].stamp_ns == 40_000_000


def test_bad_input_is_handled():
    cams = ring(4)
    init = Initialiser({c.name: c for c in cams}, InitConfig(fit_smpl=False))
    assert init.process_window([]) == []
    # frame 0: nobody anywhere; frame 1: cam2 missing, cam0 has NaN and out-of-image joints
    frames = [MultiViewFrame(0, 0, {c.name: ViewFrame(camera=c) for c in cams})]
    f1 = make_frame(cams, 1, walkers(1), drop=("cam2",))
    kp = f1.views["cam0"].keypoints[0]
    kp.points[3] = np.nan
    kp.points[4] = (5000.0, -300.0)
    frames.append(f1)
    # frame 2: five people (more than the two walking) and one more seen by cam1 only
    many = walkers(2) + [body25((x, -1.5), 0.5) for x in (-1.2, 0.0, 1.2)]
    lonely = PersonKeypoints2D.from_array(observe(cams[1], body25((2.5, 2.5))).astype(np.float32), "body25")
    frames.append(make_frame(cams, 2, many, extra={"cam1": lonely}))
    out = init.process_window(frames)
    assert len(out[0]) == 0 and len(out[1]) == 2 and len(out[2]) == 5
    for person in out[1].people:
        assert np.isfinite(person.joints).all() and person.body_model == ""
    capped = Initialiser({c.name: c for c in cams}, InitConfig(fit_smpl=False, tracker=TrackerConfig(max_people=3)))
    assert len(capped.process_window([make_frame(cams, 0, many)])[0]) == 3


def test_inconsistent_input_raises_naming_the_camera():
    cams = ring(3)
    init = Initialiser({c.name: c for c in cams}, InitConfig(fit_smpl=False))
    coco = PersonKeypoints2D(points=np.zeros((17, 2)), scores=np.ones(17), skeleton="coco17")
    frame = make_frame(cams, 0, walkers(0), extra={"cam2": coco})
    with pytest.raises(InitError, match="camera 'cam2'.*coco17"):
        init.process_window([frame])
    moved = cams[1].replace(t=cams[1].t + 0.1)
    other = MultiViewFrame(0, 0, {"cam1": ViewFrame(camera=moved, keypoints=make_frame(cams, 0, walkers(0))
                                                    .views["cam1"].keypoints)})
    with pytest.raises(InitError, match="camera 'cam1'.*differs"):
        Initialiser({c.name: c for c in cams}, InitConfig(fit_smpl=False)).process_window([other])
    weird = PersonKeypoints2D(points=np.zeros((5, 2)), scores=np.ones(5), skeleton="hand5")
    with pytest.raises(InitError, match="not supported"):
        Initialiser({c.name: c for c in cams}, InitConfig(fit_smpl=False)).process_window(
            [MultiViewFrame(0, 0, {"cam0": ViewFrame(camera=cams[0], keypoints=[weird])})])
    with pytest.raises(InitError, match="no cameras"):
        Initialiser({}, InitConfig(fit_smpl=False))


def test_coco17_stream_is_tracked_and_fitted(model):
    cams = ring(4)
    to_coco = [0, 16, 15, 18, 17, 5, 2, 6, 3, 7, 4, 12, 9, 13, 10, 14, 11]       # BODY_25 -> COCO-17
    frames = []
    for f in range(3):
        views = {c.name: ViewFrame(camera=c, keypoints=[
            PersonKeypoints2D.from_array(observe(c, X[to_coco]).astype(np.float32), "coco17") for X in walkers(f)])
            for c in cams}
        frames.append(MultiViewFrame(f, f, views))
    fast = SMPLFitConfig(shape_iterations=10, global_iterations=5, pose_iterations=10)
    config = InitConfig(smpl_fit=fast, output_joints="skeleton")
    out = Initialiser({c.name: c for c in cams}, config, body_model=model).process_window(frames)
    assert [len(p) for p in out] == [2, 2, 2]
    person = out[0].people[0]
    assert person.joint_set == "coco17" and person.joints.shape == (17, 3)
    err = min(np.linalg.norm(person.joints - X[to_coco], axis=1).mean() for X in walkers(0))
    assert err < 0.1                                    # SMPL keypoints near a hand-made skeleton

    # By default fitted people carry the body model's 24 SMPL joints, those of their own parameters.
    default = Initialiser({c.name: c for c in cams}, InitConfig(smpl_fit=fast), body_model=model)
    person = default.process_window(frames)[0].people[0]
    assert person.joint_set == "smpl24" and person.joints.shape == (24, 3)
    f = lambda a: torch.as_tensor(np.asarray(a, dtype=np.float32)[None])
    posed = model(f(person.betas), f(person.global_orient), f(person.body_pose), f(person.transl)).joints[0]
    assert np.allclose(person.joints, posed.numpy(), atol=1e-5)


def test_a_whole_recording_window_gives_a_person_lost_for_long_one_id():
    """Person B is unseen for 70 frames, past the online re-finding (60): live it comes back under a new id;
    a window of the whole recording (the refiner's --offline) stitches it back under its first id."""
    cams = ring(4)
    still = [body25((-0.8, 0.0), 0.0), body25((0.8, 0.0), np.pi)]
    frames = [make_frame(cams, f, still if not 10 <= f < 80 else still[:1]) for f in range(100)]
    config = InitConfig(fit_smpl=False, temporal=TemporalConfig(sigma=0.0))

    def ids_of_b(stitch: bool) -> set[int]:
        out = Initialiser({c.name: c for c in cams}, replace(config, stitch=stitch)).process_window(frames)
        assert [len(p) for p in out] == [1 if 10 <= f < 80 else 2 for f in range(100)]
        return {p.track_id for pf in out for p in pf.people if np.nanmean(p.joints[:, 0]) > 0}

    assert len(ids_of_b(stitch=False)) == 2           # online: a new id after the gap
    stitched = ids_of_b(stitch=True)
    assert len(stitched) == 1                         # offline: one person, one id
