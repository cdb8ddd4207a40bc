"""ROS4HRI body detectors as the keypoint input: REP-155 topics per camera, hri_msgs/Skeleton2D per body.

The sample bag's BODY_25 detections are republished as a REP-155 detector would (an IdsList on
/camN/humans/bodies/tracked, one Skeleton2D per body on /camN/humans/bodies/<id>/skeleton2d, built from the
official definitions and serialised to CDR in the bag); the refiner must find the same people as from our
own PersonKeypoints2DArray carrying the same 18 joints (MidHip and feet missing in both).
"""
from __future__ import annotations

import numpy as np
import pytest

from avatarpose_core.capture import PersonKeypoints2D
from avatarpose_core.rosmsg import get_typestore, keypoints_from_msg, keypoints_to_msg
from avatarpose_core.rosmsg.hri import body_topic, ids_list, keypoints_to_skeleton, skeleton_to_keypoints
from avatarpose_core.rosmsg.typestore import HRI_SKELETON_2D
from avatarpose_ros.config import RefinerConfig
from avatarpose_ros.hri_inputs import HriCollector
from avatarpose_ros.transports.bag import run_bag

from ros_bagtools import as_rep155_detector, keypoints_only, rewrite_bag

NO_SOURCE = [8, 19, 20, 21, 22, 23, 24]  # BODY_25 joints Skeleton2D does not carry (MidHip, feet)
FAST = RefinerConfig(preset="joints", window=16, stride=16)
FIT = RefinerConfig(window=16, stride=16)  # the default preset: triangulation, tracking and the SMPL fit


def _as_a_detector_sends_them(person: PersonKeypoints2D, width: int, height: int) -> PersonKeypoints2D:
    """The 2D points a REP-155 detector can express: 18 joints, float32 normalised coordinates (through CDR).

    The SMPL fit turns even float32 rounding of the inputs (1e-5 px) into mm, so "the same result" is asked of
    the same points; the conversion itself is tested to 2e-4 px in tests/core/rosmsg/test_hri.py.
    """
    store = get_typestore()
    msg = keypoints_to_skeleton(person, 0, "f", width, height)
    msg = store.deserialize_cdr(store.serialize_cdr(msg, HRI_SKELETON_2D), HRI_SKELETON_2D)
    return skeleton_to_keypoints(msg, width, height, person_id=person.person_id)


def _ours(topic, stamp, msg):
    if topic.endswith("/keypoints"):
        original = keypoints_from_msg(msg)
        people = [_as_a_detector_sends_them(p, msg.image_width, msg.image_height) for p in original]
        for got, want in zip(people, original):
            assert (got.scores[NO_SOURCE] == 0).all()
            keep = got.valid
            assert keep.sum() == (want.valid.sum() - want.valid[NO_SOURCE].sum())
            np.testing.assert_allclose(got.points[keep], want.points[keep], atol=1e-3)
        msg = keypoints_to_msg(people, stamp, msg.header.frame_id, msg.image_width, msg.image_height,
                               skeleton="body25")
    yield topic, stamp, msg


def _as_hri(drop=()):
    return as_rep155_detector(drop, body_id=lambda camera, stamp, i: f"{camera}b{i}x{stamp % 7}")  # opaque ids


@pytest.fixture(scope="module")
def ours_run(sample_bag, tmp_path_factory):
    tmp = tmp_path_factory.mktemp("ours")
    src = rewrite_bag(sample_bag, tmp / "in", keypoints_only(_ours))
    return run_bag(src, tmp / "out", FIT, progress=False)


def test_hri_bodies_give_the_same_init_result_as_our_keypoints(sample_bag, tmp_path, ours_run):
    src = rewrite_bag(sample_bag, tmp_path / "in", keypoints_only(_as_hri()))
    run = run_bag(src, tmp_path / "out", FIT.replace(keypoints_source="hri"), progress=False)
    assert run.cameras == ["cam0", "cam1", "cam2", "cam3"] and run.warnings == []
    assert run.config.keypoints_topic == "humans/bodies/tracked"
    assert len(run.results) == len(ours_run.results) == 16
    assert sum(len(f.people) for f in ours_run.results) >= 30  # two people in (nearly) every frame
    for got, want in zip(run.results, ours_run.results):
        assert [p.track_id for p in got.people] == [p.track_id for p in want.people]
        np.testing.assert_array_equal(got.joints_array(), want.joints_array())
        for a, b in zip(got.people, want.people):
            np.testing.assert_array_equal(a.body_pose, b.body_pose)
            np.testing.assert_array_equal(a.betas, b.betas)
    assert run.scores["init"].mpjpe_m == ours_run.scores["init"].mpjpe_m < 0.06


def test_a_body_whose_skeleton_never_came_is_named_and_the_rest_go_on(sample_bag, tmp_path):
    from avatarpose_core.rosmsg import BagReader
    with BagReader(sample_bag) as bag:
        stamp = next(s for _, _, s, _ in bag.messages(["/cam2/keypoints"]))
    drop = {("cam2", stamp, f"cam2b0x{stamp % 7}")}
    src = rewrite_bag(sample_bag, tmp_path / "in", keypoints_only(_as_hri(drop)))
    run = run_bag(src, tmp_path / "out", FAST.replace(keypoints_source="hri"), progress=False)
    assert len(run.results) == 16
    assert any("/cam2/humans/bodies/tracked" in w and f"cam2b0x{stamp % 7}" in w for w in run.warnings), run.warnings


def _skeleton(stamp, body="a"):
    person = PersonKeypoints2D(np.full((25, 2), 10.0), np.ones(25), "body25")
    return keypoints_to_skeleton(person, stamp, "cam0_optical_frame", 64, 48)


def test_collector_waits_for_every_listed_body_in_any_order():
    announced = []
    c = HriCollector({"cam0": "/cam0/humans/bodies/tracked"}, on_new_body=announced.append)
    ns = "/cam0/humans/bodies"
    assert c.feed(body_topic(ns, "a"), _skeleton(100)) == []           # a body before its list
    assert c.feed(f"{ns}/tracked", ids_list(["a", "b"], 100, "f")) == []
    assert announced == [body_topic(ns, "a"), body_topic(ns, "b")]      # live transports subscribe to these
    ((topic, bodies),) = c.feed(body_topic(ns, "b"), _skeleton(100))    # the last one completes the set
    assert topic == f"{ns}/tracked" and sorted(bodies.bodies) == ["a", "b"] and bodies.missing == []
    assert c.feed(body_topic(ns, "a"), _skeleton(100)) == []           # late: dropped, counted
    assert sum(c.dropped.values()) == 1
    ((_, empty),) = c.feed(f"{ns}/tracked", ids_list([], 200, "f"))     # nobody in the image: a set at once
    assert empty.bodies == {}
    assert c.feed(f"{ns}/tracked", ids_list(["c"], 300, "f")) == []    # c never comes ...
    out = c.feed(f"{ns}/tracked", ids_list([], 400, "f"))               # ... a later image completes first
    assert [b.missing for _, b in out] == [["c"], []]
    assert announced[-1] == body_topic(ns, "c") and len(announced) == 3
    assert [p.person_id for p in c.keypoints("cam0", bodies, 64, 48)] == [0, 1]
    assert not c.handles("/cam1/humans/bodies/a/skeleton2d") and c.handles(body_topic(ns, "zz"))
    assert c.feed(f"{ns}/tracked", ids_list(["a", "d"], 500, "f")) == [] and c.feed(body_topic(ns, "a"), _skeleton(500)) == []
    ((_, last),) = c.flush()                                            # end of stream: out with what came
    assert sorted(last.bodies) == ["a"] and last.missing == ["d"] and c.flush() == []


def test_keypoints_source_is_checked_and_moves_the_default_topic():
    from avatarpose_ros.errors import RefinerError
    assert RefinerConfig(keypoints_source="hri").keypoints_topic == "humans/bodies/tracked"
    assert RefinerConfig(keypoints_source="hri").replace(keypoints_source="avatarpose").keypoints_topic == "keypoints"
    assert RefinerConfig(keypoints_source="hri", keypoints_topic="det/tracked").keypoints_topic == "det/tracked"
    with pytest.raises(RefinerError, match="keypoints_source"):
        RefinerConfig(keypoints_source="openpose")
