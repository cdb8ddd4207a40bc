"""Skeleton MarkerArray and REP-155 body frames from a PeopleFrame."""

import numpy as np

from avatarpose_core.body.joint_sets import get_joint_set
from avatarpose_core.people import PeopleFrame
from avatarpose_core.rosmsg.cameras import transform_matrix
from avatarpose_core.rosmsg.markers import DELETEALL, LINE_LIST, SPHERE_LIST, skeleton_markers, track_colour
from avatarpose_core.rosmsg.tf import body_frames

from rosmsg_samples import standing_person


def test_markers_delete_all_then_bones_and_joints_per_person(store):
    a, b = standing_person(1, [0, 0, 0]), standing_person(2, [2, 0, 0])
    b.joints[0] = np.nan  # pelvis missing: its 3 bones and its sphere are not drawn
    msg = skeleton_markers(PeopleFrame(3, 2_000_000_001, [a, b]), "world", lifetime_s=0.25)
    markers = msg.markers
    assert markers[0].action == DELETEALL
    assert [(m.ns, m.id, m.type) for m in markers[1:]] == [
        ("person_1", 0, LINE_LIST), ("person_1", 1, SPHERE_LIST), ("person_2", 0, LINE_LIST), ("person_2", 1, SPHERE_LIST)]
    bones = get_joint_set("smpl24").bones
    assert len(markers[1].points) == 2 * len(bones) and len(markers[2].points) == 24
    assert len(markers[3].points) == 2 * (len(bones) - 3) and len(markers[4].points) == 23
    first = bones[0]
    assert [markers[1].points[0].x, markers[1].points[0].z] == [a.joints[first[0]][0], a.joints[first[0]][2]]
    for m in markers:
        assert (m.header.frame_id, m.header.stamp.sec, m.header.stamp.nanosec) == ("world", 2, 1)
    assert (markers[1].lifetime.sec, markers[1].lifetime.nanosec) == (0, 250_000_000)
    assert (markers[1].color.r, markers[1].color.g) != (markers[3].color.r, markers[3].color.g)
    store.serialize_cdr(msg, msg.__msgtype__)  # every field is filled in


def test_track_colours_are_distinct_and_stable():
    colours = [track_colour(i) for i in range(12)]
    assert colours == [track_colour(i) for i in range(12)]
    dists = [np.linalg.norm(np.subtract(c1, c2)) for i, c1 in enumerate(colours) for c2 in colours[i + 1:]]
    assert min(dists) > 0.05


def test_body_frames_sit_mid_hip_face_forward_z_up():
    people = [standing_person(5, [1, 2, 0], facing_deg=90.0), standing_person(-1, [0, 0, 0])]
    tf = body_frames(PeopleFrame(0, 10, people))
    assert [(t.header.frame_id, t.child_frame_id) for t in tf.transforms] == [("world", "body_5")]
    M = transform_matrix(tf.transforms[0].transform)
    np.testing.assert_allclose(M[:3, 3], [1.0, 2.0, 0.91])
    np.testing.assert_allclose(M[:3, 0], [0, 1, 0], atol=1e-12)  # facing +y
    np.testing.assert_allclose(M[:3, 2], [0, 0, 1], atol=1e-12)
