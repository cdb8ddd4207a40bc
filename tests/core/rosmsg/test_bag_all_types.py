"""End to end: every message we publish, made by our converters, through a bag and back, and decoded
by Foxglove's mcap_ros2 (an implementation independent of rosbags)."""

import numpy as np
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from avatarpose_core.capture.keypoints import PersonKeypoints2D
from avatarpose_core.people import PeopleFrame
from avatarpose_core.rosmsg import (
    BagReader,
    BagWriter,
    camera_to_camera_info,
    cameras_from_ros,
    cameras_to_tf_static,
    compressed_to_rgb,
    image_to_mask,
    image_to_rgb,
    keypoints_from_msg,
    keypoints_to_msg,
    mask_to_image,
    people_from_msg,
    people_to_msg,
    rgb_to_compressed,
    rgb_to_image,
)
from avatarpose_core.rosmsg.markers import skeleton_markers
from avatarpose_core.rosmsg.tf import body_frames

from rosmsg_samples import assert_same_camera, make_camera, standing_person

STAMP = 1_000_000_000


def test_all_our_messages_survive_a_bag_and_decode_with_foxglove(store, tmp_path):
    rng = np.random.default_rng(1)
    cam = make_camera("cam0", 2)
    rgb = rng.integers(0, 256, (48, 64, 3), dtype=np.uint8)
    mask = (rng.random((48, 64)) > 0.5).astype(np.uint8) * 255
    kps = [PersonKeypoints2D(points=rng.uniform(0, 60, (17, 2)), scores=rng.uniform(0.1, 1, 17), skeleton="coco17",
                             person_id=0)]
    people = PeopleFrame(index=0, stamp_ns=STAMP, people=[standing_person(0, [0, 0, 0]), standing_person(1, [1, 0, 0])])
    fid = "cam0_optical_frame"
    with BagWriter(tmp_path / "bag", typestore=store) as bag:
        bag.write("/tf_static", STAMP, cameras_to_tf_static([cam], typestore=store))
        bag.write("/cam0/camera_info", STAMP, camera_to_camera_info(cam, STAMP, typestore=store))
        bag.write("/cam0/image_raw", STAMP, rgb_to_image(rgb, STAMP, fid, typestore=store))
        bag.write("/cam0/image_raw/compressed", STAMP, rgb_to_compressed(rgb, STAMP, fid, fmt="png", typestore=store))
        bag.write("/cam0/mask", STAMP, mask_to_image(mask, STAMP, fid, typestore=store))
        bag.write("/cam0/keypoints", STAMP, keypoints_to_msg(kps, STAMP, fid, 64, 48, typestore=store))
        bag.write("/avatarpose/people", STAMP, people_to_msg(people, typestore=store))
        bag.write("/avatarpose/markers", STAMP, skeleton_markers(people, typestore=store))
        bag.write("/tf", STAMP, body_frames(people, typestore=store))

    with BagReader(tmp_path / "bag") as bag:
        got = {m.topic: m.msg for m in bag.messages()}
        qos = {name: t.qos[0] for name, t in bag.topics.items()}
    assert qos["/cam0/image_raw/compressed"].reliability.name == "BEST_EFFORT"
    assert qos["/avatarpose/markers"].reliability.name == "RELIABLE"
    assert_same_camera(cam, cameras_from_ros([got["/cam0/camera_info"]], got["/tf_static"])["cam0"])
    np.testing.assert_array_equal(image_to_rgb(got["/cam0/image_raw"]), rgb)
    np.testing.assert_array_equal(compressed_to_rgb(got["/cam0/image_raw/compressed"]), rgb)
    np.testing.assert_array_equal(image_to_mask(got["/cam0/mask"]), mask)
    np.testing.assert_array_equal(keypoints_from_msg(got["/cam0/keypoints"])[0].points, kps[0].points)
    back = people_from_msg(got["/avatarpose/people"])
    np.testing.assert_array_equal(back.people[1].joints, people.people[1].joints)
    assert len(got["/avatarpose/markers"].markers) == 1 + 2 * 2
    assert [t.child_frame_id for t in got["/tf"].transforms] == ["body_0", "body_1"]

    with open(tmp_path / "bag" / "bag.mcap", "rb") as fh:
        decoded = {ch.topic: msg for _, ch, _, msg in
                   make_reader(fh, decoder_factories=[DecoderFactory()]).iter_decoded_messages()}
    assert set(decoded) == set(got)
    fox_img = decoded["/cam0/image_raw"]
    np.testing.assert_array_equal(np.frombuffer(bytes(fox_img.data), np.uint8).reshape(48, 64, 3), rgb)
    assert decoded["/cam0/camera_info"].distortion_model == "plumb_bob"
    np.testing.assert_allclose(decoded["/cam0/camera_info"].k, cam.K.reshape(-1))
    assert decoded["/avatarpose/people"].people[1].joints[5].z == people.people[1].joints[5, 2]
    assert [m.ns for m in decoded["/avatarpose/markers"].markers] == ["", "person_0", "person_0", "person_1", "person_1"]
    assert decoded["/cam0/keypoints"].skeleton == "coco17"
