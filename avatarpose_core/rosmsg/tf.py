"""REP-155 body frames: one TF frame `body_<track id>` per person (origin mid-hip, x forward, z up).

The body frame's z is the world's up axis; y points from the right hip to the left hip (made
horizontal), x = y cross z is the facing direction. People without both hips are skipped.
"""

from __future__ import annotations

import logging

import numpy as np
from rosbags.typesys.store import Typestore

from avatarpose_core.body.joint_sets import get_joint_set
from avatarpose_core.people import PeopleFrame, PersonPose

from .cameras import transform_stamped
from .typestore import get_typestore

log = logging.getLogger(__name__)

_HIP_NAMES = (("left_hip", "right_hip"), ("LHip", "RHip"), ("L-Hip", "R-Hip"))
_UP = np.array([0.0, 0.0, 1.0])


def body_frame_name(track_id: int) -> str:
    return f"body_{track_id}"


def body_pose(person: PersonPose) -> np.ndarray | None:
    """(4, 4) body frame -> world of a person, or None without both hip joints (or with a vertical
    hip line)."""
    names = get_joint_set(person.joint_set).names
    for left, right in _HIP_NAMES:
        if left in names and right in names:
            l_hip, r_hip = person.joints[names.index(left)], person.joints[names.index(right)]
            break
    else:
        return None
    if not (np.isfinite(l_hip).all() and np.isfinite(r_hip).all()):
        return None
    y = l_hip - r_hip
    y = y - _UP * (y @ _UP)
    norm = np.linalg.norm(y)
    if norm < 1e-6:
        return None
    y = y / norm
    M = np.eye(4)
    M[:3, 0], M[:3, 1], M[:3, 2] = np.cross(y, _UP), y, _UP
    M[:3, 3] = 0.5 * (l_hip + r_hip)
    return M


def body_frames(frame: PeopleFrame, world_frame: str = "world", *, typestore: Typestore | None = None):
    """A tf2_msgs/TFMessage (for /tf) with `world_frame -> body_<id>` for every tracked person with hips."""
    store = typestore or get_typestore()
    transforms = []
    for person in frame.people:
        pose = body_pose(person) if person.track_id >= 0 else None
        if pose is None:
            log.debug("frame %d: no body frame for person %d (untracked or no hips)", frame.index, person.track_id)
            continue
        transforms.append(transform_stamped(world_frame, body_frame_name(person.track_id), pose, frame.stamp_ns,
                                            typestore=store))
    return store.types["tf2_msgs/msg/TFMessage"](transforms=transforms)
