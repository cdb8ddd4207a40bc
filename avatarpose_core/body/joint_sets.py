"""Named keypoint conventions (SMPL, COCO, OpenPose BODY_25, SKEL19, Shelf/Campus) with their skeleton bones.

A joint set only names points and the bones drawn between them; where each point lies on a body is the
business of the body model's keypoint regressors (`BodyModel.keypoints`).
"""
from __future__ import annotations

from dataclasses import dataclass

from .errors import BodyModelError


@dataclass(frozen=True)
class JointSet:
    """A keypoint convention: `names[j]` is point j; `bones` are index pairs for skeleton drawing."""

    name: str
    names: tuple[str, ...]
    bones: tuple[tuple[int, int], ...]

    def __len__(self) -> int:
        return len(self.names)

    def index(self, joint_name: str) -> int:
        """Index of `joint_name`; raises BodyModelError if this set has no such point."""
        try:
            return self.names.index(joint_name)
        except ValueError:
            raise BodyModelError(f"joint set {self.name!r} has no joint {joint_name!r}") from None


def _bones(names: tuple[str, ...], pairs: list[tuple[str, str]]) -> tuple[tuple[int, int], ...]:
    return tuple((names.index(a), names.index(b)) for a, b in pairs)


SMPL24_NAMES = (
    "pelvis", "left_hip", "right_hip", "spine1", "left_knee", "right_knee", "spine2", "left_ankle",
    "right_ankle", "spine3", "left_foot", "right_foot", "neck", "left_collar", "right_collar", "head",
    "left_shoulder", "right_shoulder", "left_elbow", "right_elbow", "left_wrist", "right_wrist",
    "left_hand", "right_hand",
)
#: Kinematic parent of each SMPL joint (-1 for the root), the same tree as SMPL's kintree_table.
SMPL24_PARENTS = (-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19, 20, 21)

COCO17_NAMES = (
    "nose", "left_eye", "right_eye", "left_ear", "right_ear", "left_shoulder", "right_shoulder",
    "left_elbow", "right_elbow", "left_wrist", "right_wrist", "left_hip", "right_hip", "left_knee",
    "right_knee", "left_ankle", "right_ankle",
)
_COCO17_BONES = [
    ("left_ankle", "left_knee"), ("left_knee", "left_hip"), ("right_ankle", "right_knee"),
    ("right_knee", "right_hip"), ("left_hip", "right_hip"), ("left_shoulder", "left_hip"),
    ("right_shoulder", "right_hip"), ("left_shoulder", "right_shoulder"), ("left_shoulder", "left_elbow"),
    ("right_shoulder", "right_elbow"), ("left_elbow", "left_wrist"), ("right_elbow", "right_wrist"),
    ("left_eye", "right_eye"), ("nose", "left_eye"), ("nose", "right_eye"), ("left_eye", "left_ear"),
    ("right_eye", "right_ear"), ("left_ear", "left_shoulder"), ("right_ear", "right_shoulder"),
]
#: The six foot points of COCO-WholeBody, in its order.
FOOT6_NAMES = (
    "left_big_toe", "left_small_toe", "left_heel", "right_big_toe", "right_small_toe", "right_heel",
)
COCO23_NAMES = COCO17_NAMES + FOOT6_NAMES
_FOOT_BONES = [
    ("left_ankle", "left_big_toe"), ("left_ankle", "left_small_toe"), ("left_ankle", "left_heel"),
    ("right_ankle", "right_big_toe"), ("right_ankle", "right_small_toe"), ("right_ankle", "right_heel"),
]

BODY25_NAMES = (
    "Nose", "Neck", "RShoulder", "RElbow", "RWrist", "LShoulder", "LElbow", "LWrist", "MidHip", "RHip",
    "RKnee", "RAnkle", "LHip", "LKnee", "LAnkle", "REye", "LEye", "REar", "LEar", "LBigToe", "LSmallToe",
    "LHeel", "RBigToe", "RSmallToe", "RHeel",
)
_BODY25_BONES = [
    ("Neck", "MidHip"), ("Neck", "RShoulder"), ("Neck", "LShoulder"), ("RShoulder", "RElbow"),
    ("RElbow", "RWrist"), ("LShoulder", "LElbow"), ("LElbow", "LWrist"), ("MidHip", "RHip"),
    ("RHip", "RKnee"), ("RKnee", "RAnkle"), ("MidHip", "LHip"), ("LHip", "LKnee"), ("LKnee", "LAnkle"),
    ("Neck", "Nose"), ("Nose", "REye"), ("REye", "REar"), ("Nose", "LEye"), ("LEye", "LEar"),
    ("LAnkle", "LBigToe"), ("LBigToe", "LSmallToe"), ("LAnkle", "LHeel"), ("RAnkle", "RBigToe"),
    ("RBigToe", "RSmallToe"), ("RAnkle", "RHeel"),
]

SKEL19_NAMES = (
    "MidHip", "Neck", "RHip", "LHip", "Nose", "RShoulder", "LShoulder", "RKnee", "LKnee", "REar", "LEar",
    "RElbow", "LElbow", "RAnkle", "LAnkle", "RWrist", "LWrist", "LBigToe", "RBigToe",
)
_SKEL19_BONES = [
    ("MidHip", "Neck"), ("MidHip", "RHip"), ("MidHip", "LHip"), ("Neck", "Nose"), ("Neck", "RShoulder"),
    ("Neck", "LShoulder"), ("RHip", "RKnee"), ("LHip", "LKnee"), ("Nose", "REar"), ("Nose", "LEar"),
    ("RShoulder", "RElbow"), ("LShoulder", "LElbow"), ("RKnee", "RAnkle"), ("LKnee", "LAnkle"),
    ("RElbow", "RWrist"), ("LElbow", "LWrist"), ("LAnkle", "LBigToe"), ("RAnkle", "RBigToe"),
]

SHELF14_NAMES = (
    "R-Ankle", "R-Knee", "R-Hip", "L-Hip", "L-Knee", "L-Ankle", "R-Wrist", "R-Elbow", "R-Shoulder",
    "L-Shoulder", "L-Elbow", "L-Wrist", "Bottom-Head", "Top-Head",
)
_SHELF14_BONES = [
    ("R-Ankle", "R-Knee"), ("R-Knee", "R-Hip"), ("L-Hip", "L-Knee"), ("L-Knee", "L-Ankle"),
    ("R-Hip", "L-Hip"), ("R-Wrist", "R-Elbow"), ("R-Elbow", "R-Shoulder"), ("L-Shoulder", "L-Elbow"),
    ("L-Elbow", "L-Wrist"), ("R-Shoulder", "Bottom-Head"), ("L-Shoulder", "Bottom-Head"),
    ("Bottom-Head", "Top-Head"), ("R-Shoulder", "R-Hip"), ("L-Shoulder", "L-Hip"),
]

JOINT_SETS: dict[str, JointSet] = {
    "smpl24": JointSet(
        "smpl24", SMPL24_NAMES,
        tuple((p, c) for c, p in enumerate(SMPL24_PARENTS) if p >= 0),
    ),
    "coco17": JointSet("coco17", COCO17_NAMES, _bones(COCO17_NAMES, _COCO17_BONES)),
    "coco23": JointSet("coco23", COCO23_NAMES, _bones(COCO23_NAMES, _COCO17_BONES + _FOOT_BONES)),
    "body25": JointSet("body25", BODY25_NAMES, _bones(BODY25_NAMES, _BODY25_BONES)),
    "skel19": JointSet("skel19", SKEL19_NAMES, _bones(SKEL19_NAMES, _SKEL19_BONES)),
    "shelf14": JointSet("shelf14", SHELF14_NAMES, _bones(SHELF14_NAMES, _SHELF14_BONES)),
}


def get_joint_set(name: str) -> JointSet:
    """The joint set called `name` (one of `JOINT_SETS`); raises BodyModelError for an unknown name."""
    try:
        return JOINT_SETS[name]
    except KeyError:
        raise BodyModelError(f"unknown joint set {name!r}; known: {sorted(JOINT_SETS)}") from None
