"""Shared fixtures: the bundled body model and a small hand-built two-person motion (people face each
other 0.7 m apart, one waving an arm), so the renderer is tested independently of the motion modules."""
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from avatarpose_core.body import load_body_model
from avatarpose_core.synth.motion_types import Motion, PersonMotion


@pytest.fixture(scope="session")
def body_model():
    return load_body_model()


def facing_pair(frames: int = 4, gap: float = 0.7) -> Motion:
    """Two people in world Z-up, standing `gap` apart along y, facing each other."""
    t = np.arange(frames) / 30.0

    def person(y: float, yaw: float, phase: float) -> PersonMotion:
        orient = (Rotation.from_euler("z", yaw) * Rotation.from_euler("x", 90, degrees=True)).as_rotvec()
        pose = np.zeros((frames, 69))
        pose[:, (17 - 1) * 3 + 2] = 0.8 + 0.4 * np.sin(2 * np.pi * t + phase)  # right shoulder
        pose[:, (16 - 1) * 3 + 2] = -1.2  # left arm down
        return PersonMotion(np.zeros(10), np.tile(orient, (frames, 1)), pose, np.tile([0.0, y, 0.886], (frames, 1)))

    return Motion([person(gap / 2, 0.0, 0.0), person(-gap / 2, np.pi, 1.0)], 30.0, "facing_pair", "test")


@pytest.fixture(scope="session")
def pair_motion():
    return facing_pair()


@pytest.fixture(scope="session")
def long_pair_motion():
    return facing_pair(12)
