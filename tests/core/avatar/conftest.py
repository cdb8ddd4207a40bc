"""Shared fixtures of the avatar tests: the toy skinned body and look-at cameras."""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
import torch

sys.path.insert(0, str(Path(__file__).parent))

from toy_body import ToyBody, z_up_orient  # noqa: E402

from avatarpose_core.cameras import Camera  # noqa: E402


def look_at_camera(name: str, eye, target, width: int = 48, height: int = 64, focal: float = 80.0,
                   dist=(0.0, 0.0, 0.0, 0.0, 0.0)) -> Camera:
    """An OpenCV camera at `eye` looking at `target`, world Z up."""
    eye, target = np.asarray(eye, float), np.asarray(target, float)
    z = target - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    R = np.stack([x, y, z])
    K = np.array([[focal, 0, (width - 1) / 2], [0, focal, (height - 1) / 2], [0, 0, 1]])
    return Camera(name, K, np.asarray(dist, float), R, -R @ eye, width, height)


@pytest.fixture(scope="session")
def toy_body() -> ToyBody:
    return ToyBody()


def toy_pose(x: float = 0.0, y: float = 0.0, batch: int = 1, requires_grad: bool = False):
    """betas, global_orient, body_pose, transl of the toy body standing at (x, y), Z up."""
    tensors = (torch.zeros(batch, 1), z_up_orient(batch), torch.zeros(batch, 6),
               torch.tensor([[x, y, 0.9]]).repeat(batch, 1))
    return tuple(t.clone().requires_grad_(requires_grad) for t in tensors)


@pytest.fixture(scope="module")
def single_thread():
    """The avatar tests run tiny tensors, where OpenMP hand-offs cost more than they save (and are
    badly hurt on a loaded machine): run them on one thread, then restore the setting."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)
