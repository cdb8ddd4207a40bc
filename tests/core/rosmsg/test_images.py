"""Image / CompressedImage <-> numpy: every encoding, padded rows, byte order, and clear refusals."""

import numpy as np
import pytest

from avatarpose_core.rosmsg import RosMsgError
from avatarpose_core.rosmsg.images import (
    compressed_to_rgb,
    image_to_array,
    image_to_mask,
    image_to_rgb,
    mask_to_image,
    rgb_to_compressed,
    rgb_to_image,
)

from rosmsg_samples import header

RNG = np.random.default_rng(3)
RGB = RNG.integers(0, 256, (6, 5, 3), dtype=np.uint8)


def raw_image(store, pixels: np.ndarray, encoding: str, *, pad: int = 0, bigendian: bool = False):
    """An Image whose rows are `pad` bytes longer than the pixels need (as some drivers align rows)."""
    h, w = pixels.shape[:2]
    dt = pixels.dtype.newbyteorder(">" if bigendian else "<")
    rows = np.ascontiguousarray(pixels.astype(dt)).view(np.uint8).reshape(h, -1)
    step = rows.shape[1] + pad
    data = np.zeros((h, step), np.uint8)
    data[:, : rows.shape[1]] = rows
    data[:, rows.shape[1]:] = 0xAB  # padding must never leak into the pixels
    return store.types["sensor_msgs/msg/Image"](header=header(store, 1, "cam0_optical_frame"), height=h, width=w,
                                                encoding=encoding, is_bigendian=int(bigendian), step=step,
                                                data=data.reshape(-1))


@pytest.mark.parametrize("pad", [0, 3])
def test_every_colour_encoding_decodes_to_rgb(store, pad):
    alpha = np.full((6, 5, 1), 77, np.uint8)
    cases = {
        "rgb8": RGB, "bgr8": RGB[..., ::-1], "rgba8": np.concatenate([RGB, alpha], 2),
        "bgra8": np.concatenate([RGB[..., ::-1], alpha], 2), "8UC3": RGB[..., ::-1],
    }
    for encoding, pixels in cases.items():
        out = image_to_rgb(raw_image(store, pixels, encoding, pad=pad))
        np.testing.assert_array_equal(out, RGB, err_msg=encoding)
        assert out.flags.c_contiguous and out.flags.writeable and out.dtype == np.uint8


def test_mono8_is_grey_rgb_and_a_mask(store):
    grey = RGB[..., 0]
    msg = raw_image(store, grey, "mono8", pad=2)
    np.testing.assert_array_equal(image_to_rgb(msg), np.repeat(grey[..., None], 3, 2))
    np.testing.assert_array_equal(image_to_mask(msg), grey)


@pytest.mark.parametrize("bigendian", [False, True])
def test_mono16_keeps_16_bits_in_native_order_and_is_refused_as_rgb(store, bigendian):
    depth = RNG.integers(0, 65536, (6, 5), dtype=np.uint16)
    msg = raw_image(store, depth, "mono16", pad=2, bigendian=bigendian)
    out = image_to_array(msg)
    np.testing.assert_array_equal(out, depth)
    assert out.dtype == np.uint16 and out.dtype.isnative
    with pytest.raises(RosMsgError, match="/cam0/depth.*mono16.*image_to_array"):
        image_to_rgb(msg, topic="/cam0/depth")


def test_rgb_and_mask_round_trip_through_image_messages(store):
    for encoding in ("rgb8", "bgr8"):
        msg = rgb_to_image(RGB, 1_500_000_000, "cam1_optical_frame", encoding=encoding)
        assert (msg.encoding, msg.step, msg.header.stamp.sec, msg.header.stamp.nanosec) == (encoding, 15, 1, 500_000_000)
        back = store.deserialize_cdr(store.serialize_cdr(msg, msg.__msgtype__), msg.__msgtype__)
        np.testing.assert_array_equal(image_to_rgb(back), RGB)
    mask = RNG.random((6, 5)) > 0.5
    msg = mask_to_image(mask, 0, "cam0_optical_frame")
    assert msg.encoding == "mono8"
    np.testing.assert_array_equal(image_to_mask(msg), mask.astype(np.uint8) * 255)
    np.testing.assert_array_equal(image_to_mask(mask_to_image(mask * np.uint8(255), 0, "c")), mask * 255)


def test_bad_images_are_named(store):
    msg = raw_image(store, RGB, "rgb8")
    msg.encoding = "yuv422"
    with pytest.raises(RosMsgError, match="topic /cam3/image_raw: unsupported image encoding 'yuv422'"):
        image_to_rgb(msg, topic="/cam3/image_raw")
    short = raw_image(store, RGB, "rgb8")
    short.data = short.data[:-1]
    with pytest.raises(RosMsgError, match="needs 90 bytes, got 89"):
        image_to_rgb(short)
    narrow = raw_image(store, RGB, "rgb8")
    narrow.step = 14
    with pytest.raises(RosMsgError, match="step 14 is shorter"):
        image_to_rgb(narrow)
    with pytest.raises(RosMsgError, match="mask must be mono8"):
        image_to_mask(raw_image(store, RGB, "rgb8"), topic="/cam0/mask")
    with pytest.raises(RosMsgError, match="expected uint8"):
        rgb_to_image(RGB.astype(np.float32), 0, "cam0_optical_frame")


def test_compressed_png_is_lossless_and_jpeg_close(store):
    smooth = np.stack([*np.meshgrid(np.arange(64) * 4, np.arange(48) * 5, indexing="xy"), np.full((48, 64), 90)],
                      axis=2).astype(np.uint8)
    png = rgb_to_compressed(smooth, 7, "cam0_optical_frame", fmt="png")
    assert png.format == "rgb8; png compressed bgr8"
    np.testing.assert_array_equal(compressed_to_rgb(png), smooth)
    jpeg = rgb_to_compressed(smooth, 7, "cam0_optical_frame", fmt="jpeg", quality=95)
    assert np.abs(compressed_to_rgb(jpeg).astype(int) - smooth).mean() < 3.0
    jpeg.format = "jpeg"  # plain formats from other publishers are BGR payloads too
    assert np.abs(compressed_to_rgb(jpeg).astype(int) - smooth).mean() < 3.0
    jpeg.format = "16UC1; compressedDepth png"
    with pytest.raises(RosMsgError, match="/cam0/image_raw/compressed: unsupported CompressedImage format"):
        compressed_to_rgb(jpeg, topic="/cam0/image_raw/compressed")
    jpeg.format, jpeg.data = "jpeg", np.zeros(10, np.uint8)
    with pytest.raises(RosMsgError, match="does not decode"):
        compressed_to_rgb(jpeg)
