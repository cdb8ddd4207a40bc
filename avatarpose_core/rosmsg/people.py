"""PeopleFrame <-> avatarpose_msgs/SMPLPersonArray.

Missing joints (NaN rows in `PersonPose.joints`) travel as NaN points; `PersonPose.joint_confidence`
travels as `joint_confidence` (empty when None: "not estimated"). Reading, a joint whose
joint_confidence is 0 (another producer's way to say missing) becomes a NaN row.
"""

from __future__ import annotations

import numpy as np
from rosbags.typesys.store import Typestore

from avatarpose_core.people import PeopleError, PeopleFrame, PersonPose

from .errors import RosMsgError
from .header import make_header, stamp_ns
from .typestore import SMPL_PERSON, SMPL_PERSON_ARRAY, get_typestore


def people_to_msg(frame: PeopleFrame, world_frame: str = "world", *, typestore: Typestore | None = None):
    """An SMPLPersonArray stamped `frame.stamp_ns` in `world_frame`, one SMPLPerson per PersonPose."""
    store = typestore or get_typestore()
    T = store.types
    Point = T["geometry_msgs/msg/Point"]
    people = [
        T[SMPL_PERSON](
            track_id=int(p.track_id), body_model=p.body_model, betas=np.asarray(p.betas, np.float32),
            global_orient=np.asarray(p.global_orient, np.float32), body_pose=np.asarray(p.body_pose, np.float32),
            transl=np.asarray(p.transl, np.float32), joint_set=p.joint_set,
            joints=[Point(x=float(x), y=float(y), z=float(z)) for x, y, z in np.asarray(p.joints, np.float64)],
            joint_confidence=np.zeros(0, np.float32) if p.joint_confidence is None
            else np.asarray(p.joint_confidence, np.float32), confidence=float(p.confidence))
        for p in frame.people
    ]
    return T[SMPL_PERSON_ARRAY](header=make_header(frame.stamp_ns, world_frame, store), people=people)


def people_from_msg(msg, index: int = 0, *, topic: str = "") -> PeopleFrame:
    """A PeopleFrame (frame `index`, stamp from the header) from an SMPLPersonArray.

    Raises:
        RosMsgError: a person's arrays have the wrong sizes; names the topic, stamp and track id.
    """
    stamp = stamp_ns(msg.header)
    where = f"{f'topic {topic}' if topic else 'SMPLPersonArray'} at {stamp} ns"
    people = []
    for person in msg.people:
        joints = np.array([[pt.x, pt.y, pt.z] for pt in person.joints], dtype=np.float64).reshape(-1, 3)
        conf = np.asarray(person.joint_confidence, dtype=np.float32)
        if conf.size:
            if conf.size != len(joints):
                raise RosMsgError(f"{where}: person {person.track_id}: {conf.size} joint confidences for "
                                  f"{len(joints)} joints")
            joints[conf == 0] = np.nan
        try:
            people.append(PersonPose(
                track_id=int(person.track_id), betas=np.asarray(person.betas, np.float64),
                global_orient=np.asarray(person.global_orient, np.float64),
                body_pose=np.asarray(person.body_pose, np.float64), transl=np.asarray(person.transl, np.float64),
                joints=joints, joint_set=person.joint_set or "smpl24", confidence=float(person.confidence),
                body_model=person.body_model,
                joint_confidence=np.clip(conf.astype(np.float64), 0.0, 1.0) if conf.size else None))
        except PeopleError as exc:
            raise RosMsgError(f"{where}: {exc}") from exc
    try:
        return PeopleFrame(index=index, stamp_ns=stamp, people=people)
    except PeopleError as exc:
        raise RosMsgError(f"{where}: {exc}") from exc
