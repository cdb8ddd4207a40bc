"""Skeleton visualization_msgs/MarkerArray of a PeopleFrame, for RViz and Foxglove.

One array per frame: a DELETEALL marker first (so people who left disappear), then per person, in
namespace `person_<track id>`, a LINE_LIST of bones (id 0) and a SPHERE_LIST of joints (id 1), in a
colour fixed by the track id. A short lifetime makes stale skeletons vanish if the stream stops.
"""

from __future__ import annotations

import colorsys

import numpy as np
from rosbags.typesys.store import Typestore

from avatarpose_core.body.joint_sets import get_joint_set
from avatarpose_core.people import PeopleFrame, PersonPose

from .defaults import new_message
from .header import make_header
from .typestore import get_typestore

# visualization_msgs/Marker constants
LINE_LIST, SPHERE_LIST = 5, 7
ADD, DELETEALL = 0, 3

_GOLDEN = 0.618033988749895


def track_colour(track_id: int) -> tuple[float, float, float]:
    """A saturated RGB colour in [0, 1] for a track id; consecutive ids get far-apart hues
    (golden-ratio hue steps), untracked people (-1) are grey."""
    if track_id < 0:
        return (0.6, 0.6, 0.6)
    return colorsys.hsv_to_rgb((track_id * _GOLDEN) % 1.0, 0.85, 0.95)


def skeleton_markers(frame: PeopleFrame, world_frame: str = "world", *, lifetime_s: float = 0.2,
                     bone_width: float = 0.02, joint_size: float = 0.04, typestore: Typestore | None = None):
    """The MarkerArray drawing every person's skeleton (bones of the person's joint set) at frame.stamp_ns.

    Joints that are missing (NaN) are not drawn, nor the bones that touch them.
    """
    store = typestore or get_typestore()
    header = make_header(frame.stamp_ns, world_frame, store)
    markers = [_marker(store, header, "", 0, kind=0, action=DELETEALL, lifetime_s=0.0)]
    for person in frame.people:
        markers.extend(_person_markers(store, header, person, lifetime_s, bone_width, joint_size))
    return store.types["visualization_msgs/msg/MarkerArray"](markers=markers)


def _person_markers(store: Typestore, header, person: PersonPose, lifetime_s: float, bone_width: float,
                    joint_size: float) -> list:
    joints = np.asarray(person.joints, dtype=np.float64)
    present = np.isfinite(joints).all(axis=1)
    bones = [b for b in get_joint_set(person.joint_set).bones
             if max(b) < len(joints) and present[b[0]] and present[b[1]]]
    ends = np.asarray(bones, dtype=np.int64).reshape(-1)
    T = store.types
    r, g, b = track_colour(person.track_id)
    colour = T["std_msgs/msg/ColorRGBA"](r=r, g=g, b=b, a=1.0)
    ns = f"person_{person.track_id}"
    line = _marker(store, header, ns, 0, LINE_LIST, ADD, lifetime_s, (bone_width, 0.0, 0.0), colour, joints[ends])
    spheres = _marker(store, header, ns, 1, SPHERE_LIST, ADD, lifetime_s, (joint_size,) * 3, colour, joints[present])
    return [line, spheres]


def _marker(store: Typestore, header, ns: str, mid: int, kind: int, action: int, lifetime_s: float,
            scale=(0.0, 0.0, 0.0), colour=None, points: np.ndarray | None = None):
    T = store.types
    Point = T["geometry_msgs/msg/Point"]
    sec, frac = divmod(float(lifetime_s), 1.0)
    fields = dict(
        header=header, ns=ns, id=mid, type=kind, action=action,
        pose=new_message(store, "geometry_msgs/msg/Pose",
                         orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0)),
        scale=T["geometry_msgs/msg/Vector3"](x=scale[0], y=scale[1], z=scale[2]),
        lifetime=T["builtin_interfaces/msg/Duration"](sec=int(sec), nanosec=int(round(frac * 1e9))),
        points=[Point(x=float(x), y=float(y), z=float(z)) for x, y, z in (points if points is not None else [])])
    if colour is not None:
        fields["color"] = colour
    return new_message(store, "visualization_msgs/msg/Marker", **fields)
