"""Procedural close-contact motions: the pair touches on every frame without interpenetrating beyond
the tolerance, feet on the floor, bystanders keep their distance, deterministic with a seed."""

import numpy as np
import pytest
from scipy.spatial import cKDTree

from avatarpose_core.body import load_body_model
from avatarpose_core.body.interpenetration import penetration_per_frame
from avatarpose_core.synth.motion import MotionError, PROCEDURAL_MOTIONS, procedural_motion
from avatarpose_core.synth.retarget import RetargetConfig, motion_joints, motion_vertices, sample_betas

TOLERANCE_M = 0.015


@pytest.fixture(scope="module")
def model():
    return load_body_model()


@pytest.mark.parametrize("name", PROCEDURAL_MOTIONS)
def test_pair_touches_without_interpenetrating(model, name):
    motion = procedural_motion(name, frames=8, fps=30.0, seed=0, body_model=model)
    assert motion.num_frames == 8 and len(motion.people) == 2 and motion.name == name
    verts = motion_vertices(motion, model)
    faces = model.faces.numpy()
    depth = penetration_per_frame(verts, faces)  # measured here, independently of motion.info
    assert depth.max() <= TOLERANCE_M
    gaps = [cKDTree(verts[1, t]).query(verts[0, t])[0].min() for t in range(8)]
    assert max(gaps) < 0.01  # in contact on every frame
    lowest = verts[..., 2].min(axis=2)
    assert lowest.min() > -1e-3 and lowest.min(axis=1).max() < 1e-3  # each person stands on the floor
    # it moves (a gentle sway), but smoothly: no joint faster than 1 m/s
    joints = motion_joints(motion, model)
    speed = np.linalg.norm(np.diff(joints, axis=1), axis=-1) * 30.0
    assert 0.005 < speed.max() < 1.0


def test_bystanders_stand_or_walk_near_by(model):
    motion = procedural_motion("arm_over_shoulder", people=4, frames=6, seed=3, body_model=model)
    joints = motion_joints(motion, model)
    pelvis = joints[:, :, 0, :2]  # (P, T, 2)
    centre = pelvis[:2].mean(axis=0)
    for person in (2, 3):
        distance = np.linalg.norm(pelvis[person] - centre, axis=-1)
        assert np.all((distance > 1.2) & (distance < 3.0))
    assert motion.info["penetration_max_m"] <= TOLERANCE_M


def test_a_close_group_of_five_is_two_touching_pairs_and_one_beside_them(model):
    motion = procedural_motion("hug", people=5, frames=3, seed=1, body_model=model, group=True)
    assert len(motion.people) == 5
    verts = motion_vertices(motion, model)
    assert penetration_per_frame(verts, model.faces.numpy()).max() <= TOLERANCE_M
    for a, b in ((0, 1), (2, 3)):                      # both pairs in contact
        assert max(cKDTree(verts[b, t]).query(verts[a, t])[0].min() for t in range(3)) < 0.01
    pelvis = motion_joints(motion, model)[:, :, 0, :2]
    first = pelvis[:2].mean(axis=0)
    assert np.all(np.linalg.norm(pelvis[2:4].mean(axis=0) - first, axis=-1) < 1.3)
    assert np.all(np.linalg.norm(pelvis[4] - first, axis=-1) < 1.0)
    with pytest.raises(MotionError, match="2 to 5"):
        procedural_motion("hug", people=6, body_model=model, group=True)


def test_deterministic_and_seeded(model):
    a = procedural_motion("arm_over_shoulder", frames=2, seed=5, body_model=model)
    b = procedural_motion("arm_over_shoulder", frames=2, seed=5, body_model=model)
    for p, q in zip(a.people, b.people):
        assert np.array_equal(p.body_pose, q.body_pose) and np.array_equal(p.transl, q.transl)
    assert not np.array_equal(sample_betas(2, 5, RetargetConfig()), sample_betas(2, 6, RetargetConfig()))


def test_bad_requests_are_refused(model):
    with pytest.raises(MotionError, match="unknown procedural motion 'kiss'"):
        procedural_motion("kiss", body_model=model)
    with pytest.raises(MotionError, match="2 to 4"):
        procedural_motion("hug", people=5, body_model=model)
