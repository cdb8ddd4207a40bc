"""Calibrated cameras (numpy geometry, torch ops) and readers/writers of calibration formats."""
from avatarpose_core.cameras.camera import Camera
from avatarpose_core.cameras.errors import CalibrationError
from avatarpose_core.cameras.formats import (
    PANOPTIC_TO_Z_UP,
    camera_from_intrinsics,
    camera_pose_matrix,
    read_4da_calibration,
    read_opencv_calibration,
    read_panoptic_calibration,
    read_voxelpose_calibration,
    write_opencv_calibration,
)
from avatarpose_core.cameras.rig import camera_ring

__all__ = [
    "PANOPTIC_TO_Z_UP",
    "CalibrationError",
    "Camera",
    "camera_from_intrinsics",
    "camera_ring",
    "camera_pose_matrix",
    "read_4da_calibration",
    "read_opencv_calibration",
    "read_panoptic_calibration",
    "read_voxelpose_calibration",
    "write_opencv_calibration",
]
