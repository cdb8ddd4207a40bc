"""Every joint of every tracked person filled with a per-joint confidence; sparse rigs; close groups."""
import numpy as np
import pytest

from avatarpose_core.capture import MultiViewFrame, PersonKeypoints2D, ViewFrame
from avatarpose_core.init.completion import FILLED_MAX, JOINT_CONFIDENCE, complete_track, standing_template
from avatarpose_core.init.initialiser import InitConfig, Initialiser
from avatarpose_core.init.triangulation import TriangulationConfig, triangulate_robust
from avatarpose_core.metrics import match_people

from .rig import body25, look_at_camera, observe, ring

R_ARM = [3, 4]                    # BODY_25 R elbow, R wrist



def capture(cams, people_at, frames, noise=0.0, hide=None, seed=0):
    """MultiViewFrames of people (list of (25, 3) joints per frame from `people_at(f)`); pixel noise; `hide`:
    {camera name: joints whose detections it lacks}."""
    rng = np.random.default_rng(seed)
    out = []
    for f in range(frames):
        views = {}
        for cam in cams:
            kps = []
            for X in people_at(f):
                a = observe(cam, X)
                a[:, :2] += rng.normal(0, noise, (len(a), 2))
                if hide and cam.name in hide:
                    a[hide[cam.name], 2] = 0.0
                kps.append(PersonKeypoints2D.from_array(a.astype(np.float32), "body25"))
            views[cam.name] = ViewFrame(camera=cam, keypoints=[kps[k] for k in rng.permutation(len(kps))])
        out.append(MultiViewFrame(index=f, stamp_ns=f * 33_000_000, views=views))
    return out


def test_completion_fills_from_neighbouring_frames_then_the_template():
    x = np.stack([body25((0.1 * f, 0.0), 0.5) for f in range(6)])
    truth = x.copy()
    x[3:, 4] = np.nan                        # R wrist lost for the last frames: from its elbow's offset
    x[:, 7] = np.nan                         # L wrist never seen: the template's forearm
    conf = np.where(np.isfinite(x).all(-1), 1.0, 0.0)
    y, c = complete_track(x, conf, np.ones(6, bool), "body25")
    assert np.isfinite(y).all()
    np.testing.assert_allclose(y[3:, 4], truth[3:, 4], atol=1e-9)        # a rigid walker: exact
    assert np.linalg.norm(y[:, 7] - truth[:, 7], axis=-1).max() < 0.05
    assert (c[3:, 4] == JOINT_CONFIDENCE["temporal"]).all() and (c[:, 7] == JOINT_CONFIDENCE["skeleton"]).all()
    assert (c[np.isfinite(x).all(-1)] == 1.0).all()
    assert standing_template("coco17").shape == (17, 3)


@pytest.mark.parametrize("fit_smpl", [False, True])
def test_a_partly_seen_person_has_every_joint_and_low_confidence_where_unseen(model, fit_smpl):
    cams = ring(4)
    walker = lambda f: [body25((-0.4 + 0.03 * f, 0.1), 0.3)]          # noqa: E731
    hide = {c.name: R_ARM for c in cams[1:]}                          # the right arm: one view only
    frames = capture(cams, walker, 8, hide=hide)
    init = Initialiser({c.name: c for c in cams}, InitConfig(fit_smpl=fit_smpl, output_joints="skeleton"),
                       body_model=model)
    out = init.process_window(frames)
    for pf in out:
        (person,) = pf.people
        assert np.isfinite(person.joints).all()
        jc = person.joint_confidence
        assert jc.shape == (25,) and (jc[R_ARM] <= FILLED_MAX).all() and (np.delete(jc, R_ARM) >= 0.5).all()
        err = np.linalg.norm(person.joints - walker(pf.index)[0], axis=-1)
        assert np.delete(err, R_ARM).max() < (0.06 if fit_smpl else 0.03)   # the rig is no body model
        assert err[R_ARM].max() < 0.35                                # a plausible arm, not a measured one
    if fit_smpl:                                                      # the SMPL-24 output maps the confidences
        init24 = Initialiser({c.name: c for c in cams}, InitConfig(), body_model=model)
        person = init24.process_window(frames)[0].people[0]
        assert person.joint_set == "smpl24" and np.isfinite(person.joints).all()
        assert (person.joint_confidence[[19, 21]] <= FILLED_MAX).all()   # R elbow, R wrist
        assert (person.joint_confidence[[0, 1, 2, 16, 18, 20]] >= 0.5).all()


def test_near_parallel_pairs_make_no_point():
    a = look_at_camera("a", (5.0, 0.0, 1.0))
    b = look_at_camera("b", (-5.0, 0.0, 1.0))
    c = look_at_camera("c", (0.0, 5.0, 1.0))
    X = np.array([[0.0, 0.0, 1.0], [0.3, 0.0, 1.0]])                 # on / near the a-b baseline
    P = np.stack([cam.projection_matrix for cam in (a, b, c)])
    focal = np.array([800.0] * 3)
    uv = np.stack([np.stack([cam.project(X)[k] for cam in (a, b, c)]) for k in range(2)])
    w = np.ones((2, 3))
    w[:, 2] = 0.0                                                     # c does not see them
    assert np.isnan(triangulate_robust(P, focal, uv, w).points).all()
    assert np.isfinite(triangulate_robust(P, focal, uv, w, TriangulationConfig(min_parallax_deg=0)).points).all()
    w[:, 2] = 1.0
    np.testing.assert_allclose(triangulate_robust(P, focal, uv, w).points, X, atol=1e-6)


def test_two_cameras_find_both_people_in_contact(model):
    cams = ring(4)[:2]                                                # 90 degrees apart
    pair = lambda f: [body25((-0.22 + 0.01 * f, 0.0), 0.0), body25((0.22 + 0.01 * f, 0.05), np.pi)]  # noqa: E731
    frames = capture(cams, pair, 10, noise=1.0, seed=1)
    out = Initialiser({c.name: c for c in cams}, InitConfig(fit_smpl=False), body_model=model).process_window(frames)
    assert len({p.track_id for pf in out for p in pf.people}) == 2
    errors = []
    for pf in out:
        assert len(pf) == 2
        rows, cols, err = match_people(pf.joints_array(), np.stack(pair(pf.index)), threshold=0.5)
        assert len(rows) == 2                                         # recall 1
        errors.extend(err)
    assert np.mean(errors) < 0.05, np.mean(errors)


def test_a_close_group_of_four_keeps_four_tracks(model):
    cams = ring(4)
    spots = [(-0.3, -0.3, 0.0), (0.3, -0.3, np.pi), (-0.3, 0.35, 0.2), (0.32, 0.35, np.pi - 0.2)]
    group = lambda f: [body25((x + 0.01 * f, y), yaw) for x, y, yaw in spots]      # noqa: E731
    frames = capture(cams, group, 10, noise=1.0, seed=2)
    out = Initialiser({c.name: c for c in cams}, InitConfig(fit_smpl=False), body_model=model).process_window(frames)
    ids = {p.track_id for pf in out for p in pf.people}
    assert len(ids) == 4
    for pf in out:
        rows, cols, err = match_people(pf.joints_array(), np.stack(group(pf.index)), threshold=0.5)
        assert len(pf) == 4 and len(rows) == 4 and err.max() < 0.05
        assert not any(np.isnan(p.joints).any() for p in pf.people)
