"""Retargeting the CMU two-person takes onto the body model: joints follow the capture, contact is
kept, feet are on the floor, the pair keeps its real relative placement."""

import numpy as np
import pytest
import torch

from avatarpose_core.body import load_body_model
from avatarpose_core.shared_data import SHARED_DATA
from avatarpose_core.synth.bvh import forward_kinematics, read_bvh
from avatarpose_core.synth.motion import MotionError, closest_contact_time, load_bvh_motion
from avatarpose_core.synth.motion_types import lerp
from avatarpose_core.synth.pose_transfer import BVH_TO_WORLD, CMU_TARGET_BONES, normalised_targets
from avatarpose_core.synth.retarget import CMU_UNIT_M, motion_joints, motion_vertices

DATA = SHARED_DATA / "cmu_interaction"
pytestmark = pytest.mark.skipif(not DATA.is_dir(), reason=f"CMU interaction data not found at {DATA}")
HANDSHAKE = [DATA / "18_01.bvh", DATA / "19_01.bvh"]


@pytest.fixture(scope="module")
def model():
    return load_body_model()


@pytest.fixture(scope="module")
def handshake(model):
    return load_bvh_motion(HANDSHAKE, fps=30.0, frames=16, seed=0, body_model=model)


def test_window_is_centred_on_the_handshake(handshake, model):
    assert len(handshake.people) == 2 and handshake.num_frames == 16 and handshake.fps == 30.0
    info = handshake.info
    assert info["start_s"] == pytest.approx(info["contact_time_s"] - 7 / 30, abs=1e-9)
    joints = motion_joints(handshake, model)
    right_hands = np.linalg.norm(joints[0, :, 23] - joints[1, :, 23], axis=-1)
    # hand joints sit ~8 cm beyond the wrists: gripping hands put them within ~10 cm of each other
    assert right_hands.min() < 0.10
    assert np.median(right_hands) < 0.12
    # the hands stay together through the window: closest_contact_time finds one of those frames
    frame = round(closest_contact_time(handshake, model) * 30.0)
    assert right_hands[frame] < 0.10


def test_before_the_handshake_they_are_apart(model):
    early = load_bvh_motion(HANDSHAKE, frames=4, start=0.0, body_model=model)
    joints = motion_joints(early, model)
    assert np.linalg.norm(joints[0, :, 23] - joints[1, :, 23], axis=-1).min() > 0.8
    # the lab frame is shared: the roots are ~1.98 m apart at the start of the capture (README)
    pelvis = np.linalg.norm(joints[0, 0, 0, :2] - joints[1, 0, 0, :2])
    assert 1.6 < pelvis < 2.2


def test_joints_follow_the_capture_after_bone_length_normalisation(handshake, model):
    """Mean joint error vs the BVH rebuilt with the body's bone lengths, hip midpoints aligned.

    Measured 14 mm on the handshake (5 mm without the contact term: keeping the hands together costs
    a little, the proportions differ); a wrong bone or a flipped limb gives 40 mm and more.
    """
    joints = motion_joints(handshake, model)
    with np.errstate(invalid="ignore"):
        errors = []
        for person, path in enumerate(HANDSHAKE):
            bvh = read_bvh(path).drop_first_frames(1)
            _, positions = forward_kinematics(bvh)
            times = handshake.info["start_s"] + np.arange(16) / 30.0
            pos = lerp(positions * CMU_UNIT_M, np.arange(bvh.num_frames) / 120.0, times)
            rest = model.rest_joints(torch.as_tensor(handshake.people[person].betas[None], dtype=torch.float32))
            mid = 0.5 * (joints[person][:, 1] + joints[person][:, 2])
            target = normalised_targets(pos, bvh.skeleton.names, rest[0].double().numpy(),
                                        np.zeros((16, 3)))
            target = np.einsum("ab,tjb->tja", BVH_TO_WORLD, target) + mid[:, None]
            idx = [b.smpl for b in CMU_TARGET_BONES]
            errors.append(np.linalg.norm(joints[person][:, idx] - target[:, idx], axis=-1))
    error_mm = 1000 * np.mean(errors)
    assert error_mm < 25.0
    assert error_mm == pytest.approx(handshake.info["retarget_error_mm"], abs=8.0)
    assert handshake.info["retarget_error_mm"] < handshake.info["retarget_error_mm_transfer"]


def test_feet_on_the_floor_and_no_interpenetration(handshake, model):
    verts = motion_vertices(handshake, model)
    lowest = verts[..., 2].min(axis=2)  # (P, T)
    assert lowest.min() > -0.002
    assert np.median(lowest) < 0.03
    assert handshake.info["penetration_max_m"] <= 0.015


def test_deterministic_with_a_seed(model):
    a = load_bvh_motion(HANDSHAKE, frames=3, start=1.0, seed=7, body_model=model)
    b = load_bvh_motion(HANDSHAKE, frames=3, start=1.0, seed=7, body_model=model)
    for p, q in zip(a.people, b.people):
        assert np.array_equal(p.betas, q.betas) and np.array_equal(p.body_pose, q.body_pose)
        assert np.array_equal(p.transl, q.transl)
    assert not np.array_equal(a.people[0].betas, a.people[1].betas)


def test_a_skeleton_with_other_joint_names_is_refused(model, tmp_path):
    text = (DATA / "18_01.bvh").read_text(encoding="latin-1").replace("LeftForeArm", "LeftElbow")
    (tmp_path / "renamed.bvh").write_text(text, encoding="latin-1")
    with pytest.raises(MotionError, match=r"renamed\.bvh: no joint\(s\) LeftForeArm"):
        load_bvh_motion([tmp_path / "renamed.bvh"], body_model=model)


def test_takes_that_do_not_belong_together_are_refused(model):
    with pytest.raises(MotionError, match="not one take"):
        load_bvh_motion([DATA / "18_01.bvh", DATA / "20_11.bvh"], body_model=model)
    with pytest.raises(MotionError, match="outside"):
        load_bvh_motion(HANDSHAKE, start=2.4, frames=16, body_model=model)
