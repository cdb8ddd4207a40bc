"""PeopleFrame <-> SMPLPersonArray and keypoints <-> PersonKeypoints2DArray round trips."""

import numpy as np
import pytest

from avatarpose_core.capture.keypoints import PersonKeypoints2D
from avatarpose_core.people import PeopleError, PeopleFrame, PersonPose
from avatarpose_core.rosmsg import RosMsgError
from avatarpose_core.rosmsg.keypoints import keypoints_from_msg, keypoints_to_msg
from avatarpose_core.rosmsg.people import people_from_msg, people_to_msg

RNG = np.random.default_rng(5)


def person(track_id: int, joint_set="smpl24", n_joints=24) -> PersonPose:
    joints = RNG.normal(size=(n_joints, 3))
    joints[3] = np.nan  # a missing joint
    return PersonPose(track_id=track_id, betas=RNG.normal(size=10), global_orient=RNG.normal(size=3),
                      body_pose=RNG.normal(size=69) * 0.2, transl=RNG.normal(size=3), joints=joints,
                      joint_set=joint_set, confidence=0.625, body_model="avatarpose_open_v1")


def cdr_round_trip(store, msg):
    return store.deserialize_cdr(store.serialize_cdr(msg, msg.__msgtype__), msg.__msgtype__)


def test_people_frame_round_trips(store):
    frame = PeopleFrame(index=7, stamp_ns=1_700_000_000_123_456_789, people=[person(0), person(3, "coco17", 17)])
    msg = people_to_msg(frame, "map")
    assert (msg.header.frame_id, msg.header.stamp.sec, msg.header.stamp.nanosec) == ("map", 1_700_000_000, 123_456_789)
    back = people_from_msg(cdr_round_trip(store, msg), index=7, topic="/avatarpose/people")
    assert (back.index, back.stamp_ns, back.track_ids) == (7, frame.stamp_ns, [0, 3])
    for a, b in zip(frame.people, back.people):
        assert (b.joint_set, b.body_model, b.confidence) == (a.joint_set, a.body_model, a.confidence)
        for field in ("betas", "global_orient", "body_pose", "transl"):
            np.testing.assert_allclose(getattr(b, field), getattr(a, field), rtol=1e-6, atol=1e-6)  # float32 on the wire
        np.testing.assert_array_equal(b.joints, a.joints)  # float64 points, NaN kept
    assert people_from_msg(people_to_msg(PeopleFrame(0, 0, []))).people == []


def test_joint_confidence_round_trips_and_bad_values_are_refused(store):
    a = person(4)
    a.joints[3] = 0.0
    conf = np.linspace(0.1, 1.0, 24)
    filled = PersonPose(a.track_id, a.betas, a.global_orient, a.body_pose, a.transl, a.joints,
                        joint_confidence=conf)
    msg = cdr_round_trip(store, people_to_msg(PeopleFrame(0, 9, [filled, person(5)])))
    np.testing.assert_allclose(msg.people[0].joint_confidence, conf, rtol=1e-6)
    assert len(msg.people[1].joint_confidence) == 0            # not estimated: empty
    back = people_from_msg(msg)
    np.testing.assert_allclose(back.people[0].joint_confidence, conf, rtol=1e-6)
    assert back.people[1].joint_confidence is None
    with pytest.raises(PeopleError, match="person 4: joint_confidence must have shape"):
        PersonPose(4, a.betas, a.global_orient, a.body_pose, a.transl, a.joints, joint_confidence=conf[:5])
    with pytest.raises(PeopleError, match=r"person 4: joint_confidence must be in \[0, 1\]"):
        PersonPose(4, a.betas, a.global_orient, a.body_pose, a.transl, a.joints, joint_confidence=conf + 1)


def test_zero_joint_confidence_means_missing_and_bad_sizes_are_named(store):
    msg = people_to_msg(PeopleFrame(index=0, stamp_ns=5, people=[person(2)]))
    p = msg.people[0]
    p.joint_confidence = np.ones(24, np.float32)
    p.joint_confidence[10] = 0.0
    back = people_from_msg(msg)
    assert np.isnan(back.people[0].joints[10]).all() and np.isfinite(back.people[0].joints[11]).all()
    p.joint_confidence = np.ones(3, np.float32)
    with pytest.raises(RosMsgError, match="topic /gt at 5 ns: person 2: 3 joint confidences for 24 joints"):
        people_from_msg(msg, topic="/gt")
    p.joint_confidence = np.zeros(0, np.float32)
    p.betas = np.zeros(16, np.float32)
    with pytest.raises(RosMsgError, match="topic /gt at 5 ns.*betas"):
        people_from_msg(msg, topic="/gt")


def test_keypoints_round_trip(store):
    people = [PersonKeypoints2D(points=RNG.uniform(0, 640, (17, 2)), scores=RNG.uniform(0, 1, 17), skeleton="coco17",
                                person_id=pid) for pid in (-1, 4)]
    people[0].points[2] = np.nan
    people[1].scores[5] = 0.0
    msg = keypoints_to_msg(people, 42, "cam2_optical_frame", 640, 480)
    assert (msg.skeleton, msg.image_width, msg.image_height, msg.header.frame_id) == ("coco17", 640, 480,
                                                                                     "cam2_optical_frame")
    back = keypoints_from_msg(cdr_round_trip(store, msg))
    assert [p.person_id for p in back] == [-1, 4]
    for a, b in zip(people, back):
        np.testing.assert_array_equal(b.points, a.points)
        np.testing.assert_array_equal(b.scores, a.scores)
        np.testing.assert_array_equal(b.valid, a.valid)
    empty = keypoints_to_msg([], 0, "cam0_optical_frame", 640, 480, skeleton="body25")
    assert keypoints_from_msg(empty) == [] and empty.skeleton == "body25"


def test_keypoints_errors_are_named():
    a = PersonKeypoints2D(points=np.zeros((17, 2)), scores=np.ones(17), skeleton="coco17")
    b = PersonKeypoints2D(points=np.zeros((25, 2)), scores=np.ones(25), skeleton="body25")
    with pytest.raises(RosMsgError, match="skeletons"):
        keypoints_to_msg([a, b], 0, "cam0_optical_frame", 640, 480)
    with pytest.raises(RosMsgError, match="skeletons"):
        keypoints_to_msg([], 0, "cam0_optical_frame", 640, 480)
    msg = keypoints_to_msg([a], 0, "cam0_optical_frame", 640, 480)
    msg.people[0].y = np.zeros(16, np.float32)
    with pytest.raises(RosMsgError, match="topic /cam0/keypoints: person 0.*17 x, 16 y"):
        keypoints_from_msg(msg, topic="/cam0/keypoints")
