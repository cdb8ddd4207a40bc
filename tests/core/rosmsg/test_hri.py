"""ROS4HRI Skeleton2D <-> BODY_25 keypoints, with the messages built from the official hri_msgs definitions."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from avatarpose_core.body.joint_maps import OPENPOSE18_NAMES, OPENPOSE18_TO_BODY25, openpose18_to_body25
from avatarpose_core.body.joint_sets import BODY25_NAMES
from avatarpose_core.capture import PersonKeypoints2D
from avatarpose_core.rosmsg import RosMsgError, get_typestore
from avatarpose_core.rosmsg.hri import (body_id_of, body_topic, ids_list, keypoints_to_skeleton,
                                        skeleton_to_keypoints)
from avatarpose_core.rosmsg.typestore import HRI_IDS_LIST, HRI_SKELETON_2D, find_msg_dir


def _body25_name(constant: str) -> str:
    """hri_msgs' constant name in BODY_25's naming: RIGHT_SHOULDER -> RShoulder, NOSE -> Nose."""
    side, _, part = constant.partition("_")
    if side in ("RIGHT", "LEFT"):
        return side[0] + part.capitalize()
    return constant.capitalize()


def test_the_map_follows_the_skeleton2d_constants_of_the_definition():
    constants = get_typestore().fielddefs[HRI_SKELETON_2D][0]
    assert len(constants) == 18
    for name, _, index in constants:
        assert OPENPOSE18_NAMES[index] == _body25_name(name), name
        assert BODY25_NAMES[OPENPOSE18_TO_BODY25[index]] == _body25_name(name)
    assert sorted(set(range(25)) - set(OPENPOSE18_TO_BODY25)) == [8, 19, 20, 21, 22, 23, 24]  # MidHip, feet


def test_definitions_are_found_and_our_copy_carries_its_origin_and_licence():
    where = find_msg_dir("hri_msgs")
    assert "NormalizedPointOfInterest2D[18] skeleton" in (where / "Skeleton2D.msg").read_text()
    notice = (Path(__file__).resolve().parents[3] / "msg_defs" / "hri_msgs" / "NOTICE").read_text()
    assert "github.com/ros4hri/hri_msgs" in notice and "Apache License" in notice


def _person(rng) -> PersonKeypoints2D:
    points = rng.uniform([0, 0], [639, 479], (25, 2)).astype(np.float32)
    scores = rng.uniform(0.2, 1.0, 25).astype(np.float32)
    scores[[3, 8, 20]] = 0.0
    points[[3, 8, 20]] = np.nan
    return PersonKeypoints2D(points, scores, "body25")


def test_skeleton_round_trips_through_cdr_to_the_same_pixels():
    store = get_typestore()
    person = _person(np.random.default_rng(0))
    msg = keypoints_to_skeleton(person, 5_000_000_123, "cam0_optical_frame", 640, 480)
    assert all(0.0 <= p.x <= 1.0 and 0.0 <= p.y <= 1.0 for p in msg.skeleton)
    back = store.deserialize_cdr(store.serialize_cdr(msg, HRI_SKELETON_2D), HRI_SKELETON_2D)
    got = skeleton_to_keypoints(back, 640, 480, person_id=7)
    assert (got.skeleton, got.person_id, got.num_joints) == ("body25", 7, 25)
    want_valid = person.valid.copy()
    want_valid[[8, 19, 20, 21, 22, 23, 24]] = False  # no Skeleton2D source
    np.testing.assert_array_equal(got.valid, want_valid)
    np.testing.assert_allclose(got.points[want_valid], person.points[want_valid], atol=2e-4)
    np.testing.assert_allclose(got.scores[want_valid], person.scores[want_valid])


def test_normalised_corners_map_to_the_image_edges_in_pixel_centre_convention():
    store = get_typestore()
    point = store.types["hri_msgs/msg/NormalizedPointOfInterest2D"]
    pts = [point(x=0.0, y=0.0, c=0.9), point(x=1.0, y=1.0, c=0.8)] + [point(x=0.5, y=0.25, c=0.0)] * 16
    msg = store.types[HRI_SKELETON_2D](header=ids_list([], 0, "f").header, skeleton=pts)
    got = skeleton_to_keypoints(msg, 200, 100)
    np.testing.assert_allclose(got.points[0], [-0.5, -0.5])        # NOSE at the top-left corner
    np.testing.assert_allclose(got.points[1], [199.5, 99.5])       # NECK at the bottom-right corner
    assert got.valid.sum() == 2                                     # c = 0: missing


def test_malformed_skeletons_are_refused_naming_the_topic():
    store = get_typestore()
    point = store.types["hri_msgs/msg/NormalizedPointOfInterest2D"]
    short = store.types[HRI_SKELETON_2D](header=ids_list([], 0, "f").header, skeleton=[point(x=0.1, y=0.1, c=1.0)] * 5)
    with pytest.raises(RosMsgError, match=r"/cam1/humans/bodies/b7/skeleton2d.*5 points"):
        skeleton_to_keypoints(short, 64, 48, topic="/cam1/humans/bodies/b7/skeleton2d")
    with pytest.raises(RosMsgError, match="image size"):
        skeleton_to_keypoints(short, 0, 48)
    with pytest.raises(RosMsgError, match="body25"):
        keypoints_to_skeleton(PersonKeypoints2D(np.zeros((17, 2)), np.ones(17), "coco17"), 0, "f", 64, 48)


def test_ids_list_and_body_topics():
    store = get_typestore()
    msg = store.deserialize_cdr(store.serialize_cdr(ids_list(["a1", "b2"], 7, "cam0"), HRI_IDS_LIST), HRI_IDS_LIST)
    assert list(msg.ids) == ["a1", "b2"] and msg.header.stamp.nanosec == 7
    topic = body_topic("/cam0/humans/bodies", "a1")
    assert topic == "/cam0/humans/bodies/a1/skeleton2d"
    assert body_id_of("/cam0/humans/bodies", topic) == "a1"
    for other in ("/cam0/humans/bodies/tracked", "/cam1/humans/bodies/a1/skeleton2d",
                  "/cam0/humans/bodies/a/b/skeleton2d", "/cam0/humans/bodies//skeleton2d"):
        assert body_id_of("/cam0/humans/bodies", other) is None


def test_openpose18_to_body25_batches_and_checks_shapes():
    pts = np.arange(2 * 18 * 2, dtype=np.float32).reshape(2, 18, 2)
    p25, s25 = openpose18_to_body25(pts, np.ones((2, 18)))
    assert p25.shape == (2, 25, 2) and s25.shape == (2, 25)
    np.testing.assert_array_equal(p25[:, BODY25_NAMES.index("LEye")], pts[:, OPENPOSE18_NAMES.index("LEye")])
    assert np.isnan(p25[:, 8]).all() and (s25[:, 8] == 0).all()
    with pytest.raises(ValueError, match="18, 2"):
        openpose18_to_body25(np.zeros((17, 2)), np.zeros(17))


_ROSIDL = """
import json, sys
from rosidl_adapter.parser import parse_message_file
print(json.dumps({s.msg_name: [[str(f.type), f.name] for f in s.fields] + [[str(c.type), c.name, c.value] for c in s.constants]
                  for s in (parse_message_file("hri_msgs", p) for p in sys.argv[1:])}))
"""


def _rosidl() -> bool:
    import subprocess
    return Path("/usr/bin/python3").exists() and subprocess.run(
        ["/usr/bin/python3", "-c", "import rosidl_adapter.parser"], capture_output=True).returncode == 0


@pytest.mark.skipif(not _rosidl(), reason="Debian python3-rosidl (rosidl_adapter) not installed for /usr/bin/python3")
def test_official_rosidl_parser_reads_the_hri_msgs_copies_as_the_typestore_does():
    import json
    import subprocess
    files = sorted(str(p) for p in find_msg_dir("hri_msgs").glob("*.msg"))
    run = subprocess.run(["/usr/bin/python3", "-c", _ROSIDL, *files], capture_output=True, text=True, timeout=60)
    assert run.returncode == 0, run.stderr
    parsed = json.loads(run.stdout)
    assert parsed["Skeleton2D"][:2] == [["std_msgs/Header", "header"], ["hri_msgs/NormalizedPointOfInterest2D[18]", "skeleton"]]
    assert parsed["NormalizedPointOfInterest2D"] == [["float32", "x"], ["float32", "y"], ["float32", "c"]]
    assert parsed["IdsList"] == [["std_msgs/Header", "header"], ["string[]", "ids"]]
    constants = {name: value for _, name, value in (c for c in parsed["Skeleton2D"][2:])}
    assert constants == {name: index for name, _, index in get_typestore().fielddefs[HRI_SKELETON_2D][0]}
