"""Fixtures of the camera tests: the shared real data folder, and a distorted test camera."""
from pathlib import Path

import cv2
import numpy as np
import pytest

from avatarpose_core.cameras import Camera
from avatarpose_core.shared_data import SHARED_DATA

DATA = SHARED_DATA


@pytest.fixture(scope="session")
def data_dir() -> Path:
    if not DATA.is_dir():
        pytest.skip(f"real third-party data folder {DATA} is absent")
    return DATA


@pytest.fixture
def distorted_camera() -> Camera:
    """A 640x480 camera 3 m from the origin, with Panoptic-strength barrel distortion."""
    rvec = np.array([0.2, -0.4, 0.1])
    return Camera(name="cam0", K=[[800.0, 0.0, 322.5], [0.0, 790.0, 241.0], [0.0, 0.0, 1.0]],
                  dist=[-0.28, 0.17, 0.001, -0.0005, -0.04], R=cv2.Rodrigues(rvec)[0], t=[0.1, -0.2, 3.0],
                  width=640, height=480)


@pytest.fixture
def points_in_view(distorted_camera) -> np.ndarray:
    """(N, 3) world points that project inside the distorted camera's image."""
    rng = np.random.default_rng(0)
    X = rng.uniform(-1.5, 1.5, size=(2000, 3))
    return X[distorted_camera.visible(X)][:300]
