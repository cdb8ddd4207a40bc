"""Motion types: validation, slicing, windows and resampling with slerped rotations."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from avatarpose_core.synth.motion import Motion, MotionError, PersonMotion
from avatarpose_core.synth.motion_types import slerp_rotvecs


def _person(T, turn_deg=170.0):
    """A person whose root turns steadily about a tilted axis by turn_deg over the motion."""
    axis = np.array([0.3, 0.9, 0.3]) / np.linalg.norm([0.3, 0.9, 0.3])
    angles = np.deg2rad(np.linspace(0.0, turn_deg, T))
    orient = axis * angles[:, None]
    pose = np.zeros((T, 69))
    pose[:, 3 * 3:3 * 4] = np.stack([np.zeros(T), np.zeros(T), angles / 4], 1)  # left knee
    transl = np.stack([np.linspace(0, 1, T), np.zeros(T), np.ones(T)], 1)
    return PersonMotion(np.zeros(10), orient, pose, transl)


def test_shapes_are_checked():
    with pytest.raises(MotionError, match="body_pose"):
        PersonMotion(np.zeros(10), np.zeros((4, 3)), np.zeros((4, 60)), np.zeros((4, 3)))
    with pytest.raises(MotionError, match="different frame counts"):
        Motion([_person(4), _person(5)], 30.0, "x", "test")
    with pytest.raises(MotionError, match="non-finite"):
        PersonMotion(np.zeros(10), np.full((2, 3), np.nan), np.zeros((2, 69)), np.zeros((2, 3)))


def test_slicing_and_windows():
    motion = Motion([_person(121), _person(121)], 120.0, "m", "test")
    assert motion.num_frames == 121 and motion.duration == pytest.approx(1.0)
    part = motion[10:26]
    assert part.num_frames == 16 and part.fps == 120.0
    assert np.array_equal(part.people[1].transl, motion.people[1].transl[10:26])
    assert motion[::4].fps == 30.0
    window = motion.window(0.5, 8)
    assert np.array_equal(window.people[0].global_orient, motion.people[0].global_orient[60:68])
    with pytest.raises(MotionError, match="do not fit"):
        motion.window(0.95, 16)


def test_resampling_slerps_rotations():
    motion = Motion([_person(121)], 120.0, "m", "test")  # 1 s, root turning 170 degrees
    down = motion.resample(30.0)
    assert down.num_frames == 31 and down.fps == 30.0
    # the 30 fps frames are the 120 fps frames 0, 4, 8, ... exactly
    assert np.allclose(down.people[0].global_orient, motion.people[0].global_orient[::4], atol=1e-9)
    assert np.allclose(down.people[0].transl, motion.people[0].transl[::4])
    # between two frames the rotation is the geodesic midpoint, which a lerp of axis-angles is not
    a, b = Rotation.from_rotvec([0, 0, 3.0]), Rotation.from_rotvec([0, 0, -3.0])  # 0.28 rad apart via pi
    mid = slerp_rotvecs(np.stack([a.as_rotvec(), b.as_rotvec()])[:, None], np.array([0.0, 1.0]),
                        np.array([0.5]))[0, 0]
    assert (Rotation.from_rotvec(mid) * Rotation.from_rotvec([0, 0, np.pi]).inv()).magnitude() < 1e-9
    assert np.linalg.norm(0.5 * (a.as_rotvec() + b.as_rotvec())) < 1e-9  # the lerp: identity, wrong
    up = motion.resample(240.0)
    assert up.num_frames == 241
    step = Rotation.from_rotvec(up.people[0].global_orient[1:]) * Rotation.from_rotvec(
        up.people[0].global_orient[:-1]).inv()
    assert np.allclose(step.magnitude(), np.deg2rad(170.0) / 240, atol=1e-9)  # constant angular speed
