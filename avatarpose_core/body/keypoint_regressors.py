"""Keypoint regressors: every joint set's points as fixed linear combinations of mesh vertices.

Each body model provides a small set of *landmarks* (the 23 COCO-WholeBody body+foot points and the
crown `head_top`) as rows over its vertices. Every joint set is then composed from those landmarks and
from the model's own 24 SMPL joints (rows of its `J_regressor`, also over vertices):

- coco17 / coco23: the landmarks of the same name.
- body25 / skel19: OpenPose names; `Neck` = mid-shoulders, `MidHip` = mid-hips (as OpenPose defines them).
- shelf14: limbs from the COCO landmarks; `Bottom-Head` = the upper neck (midway between the SMPL
  `neck` and `head` joints, about chin level), `Top-Head` = the crown, as in the Shelf/Campus annotations.
- smpl24: the model's joints themselves (not regressed from posed vertices).

For real SMPL topology (6,890 vertices) the landmarks come from public SMPL vertex ids (smplx's
`vertex_ids['smplh']` for nose, eyes, ears and feet; vertex 411 for the crown) and from SMPL joints for
shoulders, elbows, wrists, hips, knees and ankles. A user may override any of this with a regressor file.
"""
from __future__ import annotations

import numpy as np

from .joint_sets import COCO23_NAMES, JOINT_SETS, SMPL24_NAMES

LANDMARK_NAMES: tuple[str, ...] = COCO23_NAMES + ("head_top",)

# Joint set name -> for each point, the terms averaged to make it ("smpl:<joint>" is an SMPL joint).
_COCO_OF_BODY25 = {
    "Nose": ["nose"], "Neck": ["left_shoulder", "right_shoulder"], "RShoulder": ["right_shoulder"],
    "RElbow": ["right_elbow"], "RWrist": ["right_wrist"], "LShoulder": ["left_shoulder"],
    "LElbow": ["left_elbow"], "LWrist": ["left_wrist"], "MidHip": ["left_hip", "right_hip"],
    "RHip": ["right_hip"], "RKnee": ["right_knee"], "RAnkle": ["right_ankle"], "LHip": ["left_hip"],
    "LKnee": ["left_knee"], "LAnkle": ["left_ankle"], "REye": ["right_eye"], "LEye": ["left_eye"],
    "REar": ["right_ear"], "LEar": ["left_ear"], "LBigToe": ["left_big_toe"],
    "LSmallToe": ["left_small_toe"], "LHeel": ["left_heel"], "RBigToe": ["right_big_toe"],
    "RSmallToe": ["right_small_toe"], "RHeel": ["right_heel"],
}
_SHELF14 = {
    "R-Ankle": ["right_ankle"], "R-Knee": ["right_knee"], "R-Hip": ["right_hip"], "L-Hip": ["left_hip"],
    "L-Knee": ["left_knee"], "L-Ankle": ["left_ankle"], "R-Wrist": ["right_wrist"],
    "R-Elbow": ["right_elbow"], "R-Shoulder": ["right_shoulder"], "L-Shoulder": ["left_shoulder"],
    "L-Elbow": ["left_elbow"], "L-Wrist": ["left_wrist"], "Bottom-Head": ["smpl:neck", "smpl:head"],
    "Top-Head": ["head_top"],
}
DEFINITIONS: dict[str, dict[str, list[str]]] = {
    "coco17": {n: [n] for n in JOINT_SETS["coco17"].names},
    "coco23": {n: [n] for n in JOINT_SETS["coco23"].names},
    "body25": _COCO_OF_BODY25,
    "skel19": {n: _COCO_OF_BODY25[n] for n in JOINT_SETS["skel19"].names},
    "shelf14": _SHELF14,
}

#: Real SMPL vertex ids (smplx vertex_ids.py, 'smplh'; head top 411 as used by SPIN and others).
SMPL_LANDMARK_VERTEX_IDS = {
    "nose": 332, "right_eye": 6260, "left_eye": 2800, "right_ear": 4071, "left_ear": 583,
    "left_big_toe": 3216, "left_small_toe": 3226, "left_heel": 3387, "right_big_toe": 6617,
    "right_small_toe": 6624, "right_heel": 6787, "head_top": 411,
}
#: Real SMPL landmarks taken as SMPL joints (rows of J_regressor).
SMPL_LANDMARK_JOINTS = {
    n: n for n in ("left_shoulder", "right_shoulder", "left_elbow", "right_elbow", "left_wrist",
                   "right_wrist", "left_hip", "right_hip", "left_knee", "right_knee", "left_ankle",
                   "right_ankle")
}
SMPL_NUM_VERTICES = 6890


def compose_joint_set_regressors(landmarks: np.ndarray, J_regressor: np.ndarray) -> dict[str, np.ndarray]:
    """Regressors (J, V) for every joint set but smpl24.

    Args:
        landmarks: (len(LANDMARK_NAMES), V) rows over vertices, in LANDMARK_NAMES order.
        J_regressor: (24, V) the model's joint regressor.
    """
    rows = {name: landmarks[i] for i, name in enumerate(LANDMARK_NAMES)}
    rows.update({f"smpl:{name}": J_regressor[i] for i, name in enumerate(SMPL24_NAMES)})
    out = {}
    for set_name, definition in DEFINITIONS.items():
        names = JOINT_SETS[set_name].names
        out[set_name] = np.stack([np.mean([rows[t] for t in definition[n]], axis=0) for n in names])
    return out


def smpl_topology_landmarks(J_regressor: np.ndarray) -> np.ndarray:
    """Landmark rows (len(LANDMARK_NAMES), 6890) for the real SMPL mesh, from public vertex ids and joints."""
    num_vertices = J_regressor.shape[1]
    landmarks = np.zeros((len(LANDMARK_NAMES), num_vertices))
    for i, name in enumerate(LANDMARK_NAMES):
        if name in SMPL_LANDMARK_VERTEX_IDS:
            landmarks[i, SMPL_LANDMARK_VERTEX_IDS[name]] = 1.0
        else:
            landmarks[i] = J_regressor[SMPL24_NAMES.index(SMPL_LANDMARK_JOINTS[name])]
    return landmarks
