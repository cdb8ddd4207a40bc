"""All calibration readers and writers in one place (they live one per format in `cameras/formats/`)."""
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
