"""Calibration file formats, one module per format; each reader returns `dict[str, Camera]`."""
from avatarpose_core.cameras.formats.camera_info import camera_from_intrinsics, camera_pose_matrix
from avatarpose_core.cameras.formats.four_d_association import read_4da_calibration
from avatarpose_core.cameras.formats.opencv_yaml import read_opencv_calibration, write_opencv_calibration
from avatarpose_core.cameras.formats.panoptic import PANOPTIC_TO_Z_UP, read_panoptic_calibration
from avatarpose_core.cameras.formats.voxelpose import read_voxelpose_calibration

__all__ = [
    "PANOPTIC_TO_Z_UP",
    "camera_from_intrinsics",
    "camera_pose_matrix",
    "read_4da_calibration",
    "read_opencv_calibration",
    "read_panoptic_calibration",
    "read_voxelpose_calibration",
    "write_opencv_calibration",
]
