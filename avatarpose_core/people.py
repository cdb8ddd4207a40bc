"""3D people: one person's SMPL parameters and joints, and all people at one frame (the pipeline's output)."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

NUM_BETAS = 10
NUM_BODY_POSE = 69  # 23 joints x axis-angle


class PeopleError(ValueError):
    """A person or people frame is malformed; the message names the track and frame at fault."""


def _vector(value, length: int, label: str, who: str) -> np.ndarray:
    try:
        a = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise PeopleError(f"{who}: {label} is not numeric ({exc})") from None
    if a.shape != (length,):
        raise PeopleError(f"{who}: {label} must have shape ({length},), got {a.shape}")
    if not np.isfinite(a).all():
        raise PeopleError(f"{who}: {label} has non-finite values")
    return a


@dataclass(eq=False)
class PersonPose:
    """One person's body at one instant, in world metres (numpy float64).

    Attributes:
        track_id: identity kept across frames (-1 if untracked).
        betas: (10,) SMPL shape.  global_orient: (3,) axis-angle of the root, canonical -> world.
        body_pose: (69,) axis-angle of the 23 other SMPL joints.  transl: (3,) metres.
        joints: (J, 3) world joint positions in `joint_set` order; NaN rows mean missing.
        confidence: in [0, 1].  body_model: `BodyModel.model_id` the parameters belong to ("" if none).
        joint_confidence: (J,) per-joint confidence in [0, 1] (low where a joint was not triangulated but
            filled from the body model, the skeleton or neighbouring frames); None if not estimated.
    """

    track_id: int
    betas: np.ndarray
    global_orient: np.ndarray
    body_pose: np.ndarray
    transl: np.ndarray
    joints: np.ndarray
    joint_set: str = "smpl24"
    confidence: float = 1.0
    body_model: str = ""
    joint_confidence: np.ndarray | None = None

    def __post_init__(self) -> None:
        if isinstance(self.track_id, bool) or not isinstance(self.track_id, (int, np.integer)):
            raise PeopleError(f"person: track_id must be an int, got {self.track_id!r}")
        self.track_id = int(self.track_id)
        who = f"person {self.track_id}"
        self.betas = _vector(self.betas, NUM_BETAS, "betas", who)
        self.global_orient = _vector(self.global_orient, 3, "global_orient", who)
        self.body_pose = _vector(self.body_pose, NUM_BODY_POSE, "body_pose", who)
        self.transl = _vector(self.transl, 3, "transl", who)
        try:
            joints = np.array(self.joints, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise PeopleError(f"{who}: joints are not numeric ({exc})") from None
        if joints.ndim != 2 or joints.shape[1] != 3:
            raise PeopleError(f"{who}: joints must have shape (J, 3), got {joints.shape}")
        if np.isinf(joints).any():
            raise PeopleError(f"{who}: joints contain inf (use NaN for missing joints)")
        self.joints = joints
        if not isinstance(self.joint_set, str) or not self.joint_set:
            raise PeopleError(f"{who}: joint_set must be a non-empty joint set name")
        confidence = float(self.confidence)
        if not 0.0 <= confidence <= 1.0:
            raise PeopleError(f"{who}: confidence must be in [0, 1], got {self.confidence!r}")
        self.confidence = confidence
        if not isinstance(self.body_model, str):
            raise PeopleError(f"{who}: body_model must be a str, got {self.body_model!r}")
        if self.joint_confidence is not None:
            jc = _vector(self.joint_confidence, len(joints), "joint_confidence", who)
            if ((jc < 0) | (jc > 1)).any():
                raise PeopleError(f"{who}: joint_confidence must be in [0, 1]")
            self.joint_confidence = jc

    @property
    def pose(self) -> np.ndarray:
        """(72,) SMPL pose vector: global_orient followed by body_pose."""
        return np.concatenate([self.global_orient, self.body_pose])


@dataclass(eq=False)
class PeopleFrame:
    """Every person at one frame. Track ids >= 0 are unique within a frame."""

    index: int
    stamp_ns: int
    people: list[PersonPose] = field(default_factory=list)

    def __post_init__(self) -> None:
        for label in ("index", "stamp_ns"):
            value = getattr(self, label)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
                raise PeopleError(f"people frame {self.index!r}: {label} must be an int, got {value!r}")
            setattr(self, label, int(value))
        self.people = list(self.people)
        seen: set[int] = set()
        for person in self.people:
            if not isinstance(person, PersonPose):
                raise PeopleError(f"people frame {self.index}: expected PersonPose, got {type(person).__name__}")
            if person.track_id >= 0:
                if person.track_id in seen:
                    raise PeopleError(f"people frame {self.index}: track id {person.track_id} appears twice")
                seen.add(person.track_id)

    @property
    def track_ids(self) -> list[int]:
        return [p.track_id for p in self.people]

    def __len__(self) -> int:
        return len(self.people)

    def get(self, track_id: int) -> PersonPose | None:
        """The person with this track id, or None."""
        return next((p for p in self.people if p.track_id == track_id), None)

    def joints_array(self) -> np.ndarray:
        """(P, J, 3) joints of every person (all must share one joint set and joint count)."""
        if not self.people:
            return np.zeros((0, 0, 3))
        sets = {(p.joint_set, p.joints.shape[0]) for p in self.people}
        if len(sets) > 1:
            raise PeopleError(f"people frame {self.index}: people have different joint sets {sorted(sets)}")
        return np.stack([p.joints for p in self.people])
