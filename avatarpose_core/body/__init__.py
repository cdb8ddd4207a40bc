"""SMPL-format body model: the bundled open model (derived from Anny) or a user's real SMPL files.

`load_body_model()` returns a `BodyModel`; joint conventions live in `joint_sets`.
"""
from .errors import BodyModelError
from .joint_sets import JOINT_SETS, JointSet, get_joint_set
from .model import BodyModel, BodyOutput, load_body_model

__all__ = [
    "BodyModel", "BodyModelError", "BodyOutput", "JOINT_SETS", "JointSet", "get_joint_set", "load_body_model",
]
