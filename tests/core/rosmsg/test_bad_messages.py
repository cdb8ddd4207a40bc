"""Bad messages are refused with the topic named, before anything large is allocated: declared image sizes,
data lengths, png/jpeg headers, CDR that does not decode, non-finite keypoints, transforms and intrinsics."""
import tracemalloc

import numpy as np
import pytest

from avatarpose_core.cameras import Camera
from avatarpose_core.rosmsg import (MAX_IMAGE_SIDE, RosMsgError, camera_to_camera_info, check_camera_info,
                                    compressed_size, compressed_to_rgb, decode_cdr, image_size, image_to_rgb,
                                    keypoints_from_msg, keypoints_to_msg, nonfinite_joints, rgb_to_compressed,
                                    rgb_to_image)
from avatarpose_core.rosmsg.cameras import transform_matrix
from avatarpose_core.capture import PersonKeypoints2D

RGB = np.random.default_rng(0).integers(0, 256, (48, 64, 3), dtype=np.uint8)


def _peak_bytes(fn) -> tuple[int, str]:
    tracemalloc.start()
    try:
        with pytest.raises(RosMsgError) as err:
            fn()
        return tracemalloc.get_traced_memory()[1], str(err.value)
    finally:
        tracemalloc.stop()


def test_a_huge_declared_image_is_refused_before_anything_is_allocated():
    msg = rgb_to_image(RGB, 5, "cam0_optical_frame")
    msg.width, msg.height, msg.step = 100_000, 100_000, 300_000
    for fn in (lambda: image_size(msg, topic="/cam0/image_raw"), lambda: image_to_rgb(msg, topic="/cam0/image_raw")):
        peak, text = _peak_bytes(fn)
        assert peak < 1_000_000 and "/cam0/image_raw" in text and "100000x100000" in text
    msg.width, msg.height, msg.step = MAX_IMAGE_SIDE, MAX_IMAGE_SIDE, 3 * MAX_IMAGE_SIDE  # in range, data too short
    peak, text = _peak_bytes(lambda: image_to_rgb(msg, topic="/cam0/image_raw"))
    assert peak < 1_000_000 and "needs" in text


def test_data_length_must_be_height_times_step_and_the_encoding_must_fit_it():
    msg = rgb_to_image(RGB, 5, "cam0_optical_frame")
    assert image_size(msg) == (64, 48)
    msg.data = np.concatenate([msg.data, np.zeros(7, np.uint8)])
    with pytest.raises(RosMsgError, match="needs 9216 bytes, got 9223"):
        image_size(msg, topic="/cam0/image_raw")
    msg = rgb_to_image(RGB, 5, "cam0_optical_frame")
    msg.encoding, msg.step = "mono8", 64  # rgb data called mono8 with mono rows: three times too long
    with pytest.raises(RosMsgError, match="mono8 64x48 with step 64 needs 3072 bytes, got 9216"):
        image_to_rgb(msg, topic="/cam0/image_raw")


def test_compressed_sizes_are_read_from_the_header_and_huge_ones_never_decoded():
    png, jpeg = (rgb_to_compressed(RGB, 5, "cam0_optical_frame", fmt=f) for f in ("png", "jpeg"))
    assert compressed_size(png) == compressed_size(jpeg) == (64, 48)
    data = bytearray(np.asarray(png.data).tobytes())
    data[16:24] = (100_000).to_bytes(4, "big") * 2  # IHDR width, height
    png.data = np.frombuffer(bytes(data), np.uint8)
    peak, text = _peak_bytes(lambda: compressed_to_rgb(png, topic="/cam0/image_raw/compressed"))
    assert peak < 1_000_000 and "100000x100000" in text
    jpeg.data = np.frombuffer(b"\xff\xd8\xff\xe0\x00\x02garbage", np.uint8)
    with pytest.raises(RosMsgError, match="does not decode"):
        compressed_size(jpeg, topic="/cam0/image_raw/compressed")


def test_cdr_that_does_not_decode_names_the_topic(store):
    raw = bytes(store.serialize_cdr(rgb_to_image(RGB, 5, "cam0_optical_frame"), "sensor_msgs/msg/Image"))
    assert decode_cdr(raw, "sensor_msgs/msg/Image").width == 64
    for bad in (raw[:40], b"\x07\x01\x00\x00" + raw[4:], b"", raw[:4] + b"\xff" * 64):
        with pytest.raises(RosMsgError, match="topic /cam0/image_raw"):
            decode_cdr(bad, "sensor_msgs/msg/Image", topic="/cam0/image_raw")


def test_inf_coordinates_and_bad_scores_are_missing_joints_not_a_lost_view():
    person = PersonKeypoints2D(points=np.arange(10, dtype=np.float32).reshape(5, 2), scores=np.ones(5), skeleton="x")
    msg = keypoints_to_msg([person], 5, "cam0_optical_frame", 64, 48)
    msg.people[0].x = np.array([np.inf, 1, 2, np.nan, 4], np.float32)
    msg.people[0].score = np.array([1, -1, np.nan, 1, np.inf], np.float32)
    assert nonfinite_joints(msg) == 4  # inf x, negative, NaN and inf scores; a NaN coordinate is just missing
    (back,) = keypoints_from_msg(msg)
    assert back.valid.tolist() == [False, False, False, False, False]
    assert np.isnan(back.points[0, 0]) and back.scores.tolist()[:3] == [1.0, 0.0, 0.0]


def test_non_finite_transforms_and_intrinsics_are_refused(store):
    T = store.types
    tr = T["geometry_msgs/msg/Transform"](translation=T["geometry_msgs/msg/Vector3"](x=np.nan, y=0.0, z=0.0),
                                          rotation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0))
    with pytest.raises(RosMsgError, match="non-finite translation"):
        transform_matrix(tr)
    camera = Camera("cam0", K=[[100, 0, 32], [0, 100, 24], [0, 0, 1]], dist=np.zeros(5), R=np.eye(3), t=np.zeros(3),
                    width=64, height=48)
    info = camera_to_camera_info(camera)
    check_camera_info(info, "cam0")
    for field, value in (("k", np.array([np.nan, 0, 32, 0, 100, 24, 0, 0, 1.0])), ("d", np.array([np.inf, 0, 0, 0, 0.0])),
                         ("width", 100_000)):
        bad = camera_to_camera_info(camera)
        setattr(bad, field, value)
        with pytest.raises(RosMsgError, match="camera 'cam0'"):
            check_camera_info(bad, "cam0")
