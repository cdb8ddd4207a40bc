"""Index maps between keypoint orders that name the same points: OpenPose's 18-joint COCO order -> BODY_25.

OpenPose's COCO model (its JSON `pose_keypoints_2d` with 18 points) and ROS4HRI's hri_msgs/Skeleton2D
(constants NOSE = 0 ... RIGHT_EAR = 17, "follows OpenPose coco model convention") share one 18-joint order.
Its points are BODY_25's less MidHip and the six foot points, so detections in it become BODY_25 keypoints
(a skeleton the init stage knows) with those seven joints missing: nothing is invented. The map is data,
`OPENPOSE18_NAMES` in BODY_25's naming, checked against the Skeleton2D constants by the tests.
"""
from __future__ import annotations

import numpy as np

from .joint_sets import BODY25_NAMES

#: The 18-joint OpenPose COCO order (= hri_msgs/Skeleton2D's joint constants), in BODY_25's joint names.
OPENPOSE18_NAMES = (
    "Nose", "Neck", "RShoulder", "RElbow", "RWrist", "LShoulder", "LElbow", "LWrist", "RHip", "RKnee",
    "RAnkle", "LHip", "LKnee", "LAnkle", "LEye", "REye", "LEar", "REar",
)
#: BODY_25 index of each OpenPose-18 joint.
OPENPOSE18_TO_BODY25 = tuple(BODY25_NAMES.index(name) for name in OPENPOSE18_NAMES)


def openpose18_to_body25(points: np.ndarray, scores: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """BODY_25 points and scores from OpenPose-18 ones.

    Args:
        points: (..., 18, 2) pixels; scores: (..., 18).
    Returns:
        (..., 25, 2) float32 points (NaN where BODY_25 has no OpenPose-18 source: MidHip and the feet) and
        (..., 25) float32 scores (0 there).
    """
    points, scores = np.asarray(points, np.float32), np.asarray(scores, np.float32)
    if points.shape[-2:] != (18, 2) or scores.shape != points.shape[:-1]:
        raise ValueError(f"OpenPose-18 keypoints must be (..., 18, 2) with scores (..., 18), got {points.shape} "
                         f"and {scores.shape}")
    out_points = np.full(points.shape[:-2] + (25, 2), np.nan, np.float32)
    out_scores = np.zeros(scores.shape[:-1] + (25,), np.float32)
    out_points[..., OPENPOSE18_TO_BODY25, :] = points
    out_scores[..., OPENPOSE18_TO_BODY25] = scores
    return out_points, out_scores
