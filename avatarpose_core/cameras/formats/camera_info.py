"""Cameras from ROS sensor_msgs/CameraInfo + the /tf_static camera pose, and back.

CameraInfo gives K (9, row-major), D and its `distortion_model`, width and height; /tf_static gives
`world -> camN_optical_frame`, the camera's pose in the world (`world_T_cam`, 4x4), which is the inverse
of our world -> camera `R, t`. Only OpenCV's plumb_bob model is represented; "rational_polynomial"
(8 coefficients) is accepted only when k4, k5, k6 are zero, and other models only without distortion.
"""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from avatarpose_core.cameras.camera import Camera
from avatarpose_core.cameras.errors import CalibrationError

PLUMB_BOB = "plumb_bob"
RATIONAL_POLYNOMIAL = "rational_polynomial"


def _plumb_bob(name: str, D: np.ndarray, model: str) -> np.ndarray:
    """D of any supported model -> (5,) k1 k2 p1 p2 k3, refusing coefficients we cannot represent."""
    if D.size == 0 or not np.any(D):
        return np.zeros(5)
    if model == PLUMB_BOB:
        if D.size not in (4, 5):
            raise CalibrationError(f"camera {name!r}: plumb_bob distortion needs 4 or 5 coefficients, got {D.size}")
        return np.pad(D, (0, 5 - D.size))
    if model == RATIONAL_POLYNOMIAL:
        if D.size < 5:
            raise CalibrationError(f"camera {name!r}: rational_polynomial distortion needs >= 5 coefficients, "
                                   f"got {D.size}")
        if np.any(D[5:]):
            raise CalibrationError(f"camera {name!r}: rational_polynomial distortion with nonzero k4..k6 "
                                   f"{D[5:].tolist()} is not supported (only plumb_bob k1 k2 p1 p2 k3)")
        return D[:5].copy()
    raise CalibrationError(f"camera {name!r}: distortion model {model!r} with nonzero coefficients is not "
                           f"supported (only {PLUMB_BOB!r}, or {RATIONAL_POLYNOMIAL!r} with k4..k6 = 0)")


def camera_from_intrinsics(name: str, K: Sequence[float] | np.ndarray, D: Sequence[float] | np.ndarray,
                           width: int, height: int, world_T_cam: np.ndarray,
                           distortion_model: str = PLUMB_BOB) -> Camera:
    """Build a Camera from CameraInfo fields and the camera's pose in the world.

    Args:
        name: camera name (e.g. "cam0").
        K: 9 numbers row-major (CameraInfo.k) or a 3x3 matrix.
        D: distortion coefficients (CameraInfo.d), interpreted per `distortion_model`.
        width, height: image size.
        world_T_cam: (4, 4) rigid transform camera optical frame -> world (the TF `world -> cam` pose).
    Raises:
        CalibrationError: naming the camera and the field at fault.
    """
    try:
        K = np.asarray(K, dtype=np.float64).reshape(3, 3)
    except ValueError:
        raise CalibrationError(f"camera {name!r}: K must have 9 numbers, got {np.size(K)}") from None
    D = np.asarray(D, dtype=np.float64).reshape(-1)
    if not np.isfinite(D).all():
        raise CalibrationError(f"camera {name!r}: D has non-finite values")
    T = np.asarray(world_T_cam, dtype=np.float64)
    if T.shape != (4, 4):
        raise CalibrationError(f"camera {name!r}: world_T_cam must be (4, 4), got {T.shape}")
    if not np.allclose(T[3], [0.0, 0.0, 0.0, 1.0]):
        raise CalibrationError(f"camera {name!r}: world_T_cam last row must be [0, 0, 0, 1], got {T[3].tolist()}")
    R = T[:3, :3].T
    return Camera(name=name, K=K, dist=_plumb_bob(name, D, distortion_model), R=R, t=-R @ T[:3, 3],
                  width=width, height=height)


def camera_pose_matrix(camera: Camera) -> np.ndarray:
    """(4, 4) world_T_cam: the camera optical frame's pose in the world (for /tf_static)."""
    T = np.eye(4)
    T[:3, :3] = camera.R.T
    T[:3, 3] = camera.center
    return T
