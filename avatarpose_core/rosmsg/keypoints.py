"""list[PersonKeypoints2D] <-> avatarpose_msgs/PersonKeypoints2DArray (one camera image's detections)."""

from __future__ import annotations

import numpy as np
from rosbags.typesys.store import Typestore

from avatarpose_core.capture.errors import CaptureError
from avatarpose_core.capture.keypoints import PersonKeypoints2D

from .errors import RosMsgError
from .header import make_header
from .typestore import PERSON_KEYPOINTS_2D, PERSON_KEYPOINTS_2D_ARRAY, get_typestore


def keypoints_to_msg(people: list[PersonKeypoints2D], stamp_ns: int, frame_id: str, image_width: int,
                     image_height: int, *, skeleton: str | None = None, typestore: Typestore | None = None):
    """A PersonKeypoints2DArray in camera optical frame `frame_id`, stamped like its image.

    `skeleton` defaults to the people's (all must share one); it must be given for an empty list.
    """
    names = {p.skeleton for p in people}
    if skeleton is None:
        if len(names) != 1:
            raise RosMsgError(f"keypoints for {frame_id!r}: give `skeleton`: people have skeletons {sorted(names)}")
        skeleton = names.pop()
    elif names - {skeleton}:
        raise RosMsgError(f"keypoints for {frame_id!r}: skeleton {skeleton!r} but people have {sorted(names)}")
    store = typestore or get_typestore()
    T = store.types
    msgs = [T[PERSON_KEYPOINTS_2D](
        person_id=int(p.person_id), x=np.array(p.points[:, 0], np.float32), y=np.array(p.points[:, 1], np.float32),
        score=np.array(p.scores, np.float32)) for p in people]
    return T[PERSON_KEYPOINTS_2D_ARRAY](header=make_header(stamp_ns, frame_id, store), skeleton=skeleton,
                                        image_width=int(image_width), image_height=int(image_height), people=msgs)


def keypoints_from_msg(msg, *, topic: str = "") -> list[PersonKeypoints2D]:
    """The people of a PersonKeypoints2DArray, each with the array's skeleton.

    A joint with an inf coordinate (made NaN) or a non-finite or negative score (made 0) is missing:
    detectors write NaN, inf or -1 for joints they did not find, and one such joint must not cost the view.
    `nonfinite_joints(msg)` counts them, for callers that report it.

    Raises:
        RosMsgError: x, y and score of a person differ in length; names the topic and person.
    """
    where = f"topic {topic}" if topic else f"PersonKeypoints2DArray in {msg.header.frame_id!r}"
    out = []
    for i, person in enumerate(msg.people):
        x, y, score = (np.array(v, np.float32) for v in (person.x, person.y, person.score))
        if not x.size == y.size == score.size:
            raise RosMsgError(f"{where}: person {i} (id {person.person_id}) has {x.size} x, {y.size} y and "
                              f"{score.size} score values")
        x[np.isinf(x)], y[np.isinf(y)] = np.nan, np.nan
        score[~np.isfinite(score) | (score < 0)] = 0.0
        try:
            out.append(PersonKeypoints2D(points=np.stack([x, y], axis=1), scores=score, skeleton=msg.skeleton,
                                         person_id=int(person.person_id)))
        except CaptureError as exc:
            raise RosMsgError(f"{where}: person {i}: {exc}") from exc
    return out


def nonfinite_joints(msg) -> int:
    """Joints of a PersonKeypoints2DArray with an inf coordinate or an inf, NaN or negative score (NaN
    coordinates are the documented way to say missing and are not counted)."""
    count = 0
    for person in msg.people:
        x, y, score = (np.asarray(v, np.float32) for v in (person.x, person.y, person.score))
        if x.size == y.size == score.size:
            count += int(np.count_nonzero(np.isinf(x) | np.isinf(y) | ~np.isfinite(score) | (score < 0)))
    return count
