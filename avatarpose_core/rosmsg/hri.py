"""ROS4HRI (REP-155) 2D bodies <-> keypoints: hri_msgs/Skeleton2D of one camera image <-> PersonKeypoints2D.

A REP-155 body detector publishes, per image, `<ns>/humans/bodies/tracked` (hri_msgs/IdsList: the ids of
the bodies seen, stamped like the image) and one `<ns>/humans/bodies/<body_id>/skeleton2d`
(hri_msgs/Skeleton2D) per body. Skeleton2D holds 18 points in OpenPose's COCO order, normalised to [0, 1]
over the image with (0, 0) at its top-left corner, and a confidence c per point. In our pixel-centre
convention (pixels centred on integers, the image spanning [-0.5, W - 0.5]) that is u = x * W - 0.5,
v = y * H - 0.5, with W, H from the camera's CameraInfo. c <= 0 (or not finite) means missing. The 18
points become BODY_25 keypoints (`avatarpose_core.body.joint_maps`: MidHip and feet missing).
"""
from __future__ import annotations

from collections.abc import Iterable

import numpy as np
from rosbags.typesys.store import Typestore

from avatarpose_core.body.joint_maps import OPENPOSE18_NAMES, OPENPOSE18_TO_BODY25, openpose18_to_body25
from avatarpose_core.capture.errors import CaptureError
from avatarpose_core.capture.keypoints import PersonKeypoints2D

from .errors import RosMsgError
from .header import make_header
from .typestore import HRI_IDS_LIST, HRI_SKELETON_2D, get_typestore

NUM_JOINTS = len(OPENPOSE18_NAMES)
SKELETON = "body25"  # the joint set the bodies become
TRACKED = "tracked"
SKELETON_2D = "skeleton2d"


def body_topic(bodies_ns: str, body_id: str) -> str:
    """The Skeleton2D topic of one body: ("/cam0/humans/bodies", "a1b2") -> "/cam0/humans/bodies/a1b2/skeleton2d"."""
    return f"{bodies_ns.rstrip('/')}/{body_id}/{SKELETON_2D}"


def body_id_of(bodies_ns: str, topic: str) -> str | None:
    """The body id a topic is the Skeleton2D of (under `bodies_ns`), or None for any other topic."""
    head = bodies_ns.rstrip("/") + "/"
    if not topic.startswith(head) or not topic.endswith("/" + SKELETON_2D):
        return None
    body = topic[len(head): -len(SKELETON_2D) - 1]
    return body if body and "/" not in body else None


def skeleton_to_keypoints(msg, width: int, height: int, *, person_id: int = -1, topic: str = "") -> PersonKeypoints2D:
    """One Skeleton2D as BODY_25 pixel keypoints of an image `width` x `height`.

    Raises:
        RosMsgError: not 18 points, or an unusable image size; names the topic.
    """
    where = f"topic {topic}" if topic else "Skeleton2D"
    if int(width) <= 0 or int(height) <= 0:
        raise RosMsgError(f"{where}: image size {width}x{height} is not usable to scale normalised points")
    if len(msg.skeleton) != NUM_JOINTS:
        raise RosMsgError(f"{where}: Skeleton2D has {len(msg.skeleton)} points, hri_msgs defines {NUM_JOINTS}")
    xyc = np.array([(p.x, p.y, p.c) for p in msg.skeleton], np.float64).reshape(NUM_JOINTS, 3)
    present = np.isfinite(xyc).all(axis=1) & (xyc[:, 2] > 0)
    points = np.where(present[:, None], xyc[:, :2] * [width, height] - 0.5, np.nan)
    scores = np.where(present, xyc[:, 2], 0.0)
    points25, scores25 = openpose18_to_body25(points, scores)
    try:
        return PersonKeypoints2D(points=points25, scores=scores25, skeleton=SKELETON, person_id=int(person_id))
    except CaptureError as exc:
        raise RosMsgError(f"{where}: {exc}") from exc


def keypoints_to_skeleton(person: PersonKeypoints2D, stamp_ns: int, frame_id: str, width: int, height: int, *,
                          typestore: Typestore | None = None):
    """The Skeleton2D a REP-155 detector would publish for BODY_25 keypoints (its 18 points; missing -> c 0).

    Raises:
        RosMsgError: the keypoints are not BODY_25.
    """
    if person.skeleton != SKELETON or person.num_joints != 25:
        raise RosMsgError(f"Skeleton2D from keypoints: need body25, got {person.skeleton!r} "
                          f"({person.num_joints} joints)")
    store = typestore or get_typestore()
    T = store.types
    idx = list(OPENPOSE18_TO_BODY25)
    valid = person.valid[idx]
    uv = person.points[idx].astype(np.float64)
    xy = np.where(valid[:, None], (uv + 0.5) / [width, height], 0.0)
    c = np.where(valid, person.scores[idx], 0.0)
    point = T["hri_msgs/msg/NormalizedPointOfInterest2D"]
    return T[HRI_SKELETON_2D](header=make_header(stamp_ns, frame_id, store),
                              skeleton=[point(x=float(x), y=float(y), c=float(s)) for (x, y), s in zip(xy, c)])


def ids_list(body_ids: Iterable[str], stamp_ns: int, frame_id: str, *, typestore: Typestore | None = None):
    """An hri_msgs/IdsList (what `/humans/bodies/tracked` carries) of `body_ids`."""
    store = typestore or get_typestore()
    return store.types[HRI_IDS_LIST](header=make_header(stamp_ns, frame_id, store), ids=[str(b) for b in body_ids])
