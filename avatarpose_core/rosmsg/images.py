"""sensor_msgs/Image and CompressedImage <-> numpy images (RGB uint8 (H, W, 3), masks uint8 (H, W)).

Decoding honours `step` (rows may be padded) and `is_bigendian`, and is vectorised: a strided view of
the message buffer, then one copy or one cv2 colour conversion (640x480: ~0.1 ms; see the report).
Declared sizes are checked before anything is allocated: a side over MAX_IMAGE_SIDE, or data whose length
is not height * step, is refused (`image_size` / `compressed_size` read the declared size alone, so a
caller can compare it with the camera's first).
"""

from __future__ import annotations

import cv2
import numpy as np
from rosbags.typesys.store import Typestore

from .errors import RosMsgError
from .header import make_header
from .typestore import get_typestore

# encoding -> (channels, numpy dtype); 8UC1/8UC3/16UC1 are the OpenCV-style aliases cv_bridge emits.
ENCODINGS: dict[str, tuple[int, str]] = {
    "rgb8": (3, "u1"), "bgr8": (3, "u1"), "rgba8": (4, "u1"), "bgra8": (4, "u1"),
    "mono8": (1, "u1"), "8UC1": (1, "u1"), "8UC3": (3, "u1"),
    "mono16": (1, "u2"), "16UC1": (1, "u2"), "32FC1": (1, "f4"),
}
_TO_RGB = {  # cv2 colour conversions run on strided views and beat numpy's channel flips ~50x
    "bgr8": cv2.COLOR_BGR2RGB, "8UC3": cv2.COLOR_BGR2RGB, "rgba8": cv2.COLOR_RGBA2RGB, "bgra8": cv2.COLOR_BGRA2RGB,
}
_MONO8 = {"mono8", "8UC1"}
#: the largest width or height accepted (a 16k x 16k rgb8 image is 768 MB: anything larger is a bad message)
MAX_IMAGE_SIDE = 16384


def _where(topic: str, msg) -> str:
    frame = getattr(getattr(msg, "header", None), "frame_id", "")
    return f"topic {topic}" if topic else f"image in frame {frame!r}"


def image_to_array(msg, *, topic: str = "") -> np.ndarray:
    """The pixels of a sensor_msgs/Image in their own encoding, native byte order.

    Returns:
        (H, W) for one-channel encodings, (H, W, C) otherwise; uint8, uint16 or float32. A view of
        the message data where no byte swap is needed.
    Raises:
        RosMsgError: unsupported encoding, a side over MAX_IMAGE_SIDE, data not height * step bytes, or
            step shorter than a row.
    """
    where = _where(topic, msg)
    channels, dtype = _check_declared(msg, where)
    height, width, step = int(msg.height), int(msg.width), int(msg.step)
    row_bytes = width * channels * dtype.itemsize
    data = np.asarray(msg.data, dtype=np.uint8).reshape(-1)
    rows = data[: height * step].reshape(height, step)[:, :row_bytes]
    pixels = rows.view(dtype)  # strided view over the padded rows, no copy
    pixels = pixels.reshape(height, width, channels) if channels > 1 else pixels.reshape(height, width)
    return pixels.astype(dtype.newbyteorder("="), copy=False)


def _check_declared(msg, where: str) -> tuple[int, np.dtype]:
    """Channels and dtype of an Image whose declared encoding, size, step and data length agree."""
    if msg.encoding not in ENCODINGS:
        raise RosMsgError(f"{where}: unsupported image encoding {msg.encoding!r}; "
                          f"supported: {', '.join(ENCODINGS)}")
    channels, kind = ENCODINGS[msg.encoding]
    dtype = np.dtype(kind).newbyteorder(">" if msg.is_bigendian else "<")
    height, width, step = int(msg.height), int(msg.width), int(msg.step)
    if not (0 < width <= MAX_IMAGE_SIDE and 0 < height <= MAX_IMAGE_SIDE):
        raise RosMsgError(f"{where}: declared size {width}x{height} is outside 1..{MAX_IMAGE_SIDE} px a side")
    row_bytes = width * channels * dtype.itemsize
    if step < row_bytes:
        raise RosMsgError(f"{where}: step {step} is shorter than one {msg.encoding} row of {width} px ({row_bytes} bytes)")
    size = len(msg.data)
    if size != height * step:
        raise RosMsgError(f"{where}: {msg.encoding} {width}x{height} with step {step} needs {height * step} bytes, "
                          f"got {size}")
    return channels, dtype


def image_size(msg, *, topic: str = "") -> tuple[int, int]:
    """(width, height) an Image declares, after checking that its encoding, step and data length agree
    (nothing is allocated).

    Raises:
        RosMsgError: unsupported encoding, a side outside 1..MAX_IMAGE_SIDE, data not height * step bytes.
    """
    _check_declared(msg, _where(topic, msg))
    return int(msg.width), int(msg.height)


def image_to_rgb(msg, *, topic: str = "") -> np.ndarray:
    """A colour or mono8 sensor_msgs/Image as a new contiguous RGB uint8 (H, W, 3) array (alpha dropped,
    mono8 replicated to three channels).

    Raises:
        RosMsgError: 16-bit / float encodings (depth or IR: no colour without a chosen scale; read them
            with `image_to_array`), unknown encodings, inconsistent sizes; names the topic.
    """
    pixels = image_to_array(msg, topic=topic)
    if msg.encoding == "rgb8":
        return np.array(pixels)  # a writable copy, never a view of the (read-only) message buffer
    if msg.encoding in _TO_RGB:
        return cv2.cvtColor(pixels, _TO_RGB[msg.encoding])
    if msg.encoding in _MONO8:
        return cv2.cvtColor(pixels, cv2.COLOR_GRAY2RGB)
    raise RosMsgError(f"{_where(topic, msg)}: {msg.encoding} image is not a colour image (16-bit or float data "
                      f"such as depth or IR has no RGB without a scale); read it with image_to_array")


def rgb_to_image(rgb: np.ndarray, stamp_ns: int, frame_id: str, *, encoding: str = "rgb8",
                 typestore: Typestore | None = None):
    """An RGB uint8 (H, W, 3) array as a sensor_msgs/Image in `encoding` "rgb8" or "bgr8" (no padding)."""
    rgb = np.asarray(rgb)
    if rgb.dtype != np.uint8 or rgb.ndim != 3 or rgb.shape[2] != 3:
        raise RosMsgError(f"image for frame {frame_id!r}: expected uint8 (H, W, 3) RGB, got {rgb.dtype} {rgb.shape}")
    if encoding not in ("rgb8", "bgr8"):
        raise RosMsgError(f"image for frame {frame_id!r}: can write rgb8 or bgr8, not {encoding!r}")
    pixels = rgb if encoding == "rgb8" else cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)
    return _image(pixels, 3, encoding, stamp_ns, frame_id, typestore)


def mask_to_image(mask: np.ndarray, stamp_ns: int, frame_id: str, *, typestore: Typestore | None = None):
    """A (H, W) mask (uint8 0/255, or bool) as a mono8 sensor_msgs/Image."""
    mask = np.asarray(mask)
    if mask.ndim != 2 or mask.dtype not in (np.uint8, np.bool_):
        raise RosMsgError(f"mask for frame {frame_id!r}: expected (H, W) uint8 or bool, got {mask.dtype} {mask.shape}")
    pixels = mask.astype(np.uint8) * 255 if mask.dtype == np.bool_ else mask
    return _image(pixels, 1, "mono8", stamp_ns, frame_id, typestore)


def image_to_mask(msg, *, topic: str = "") -> np.ndarray:
    """A mono8 sensor_msgs/Image as a contiguous (H, W) uint8 mask (values as stored, normally 0/255)."""
    if msg.encoding not in _MONO8:
        raise RosMsgError(f"{_where(topic, msg)}: a mask must be mono8, got {msg.encoding!r}")
    return np.array(image_to_array(msg, topic=topic))  # a writable copy


def _image(pixels: np.ndarray, channels: int, encoding: str, stamp_ns: int, frame_id: str,
           typestore: Typestore | None):
    store = typestore or get_typestore()
    height, width = pixels.shape[:2]
    return store.types["sensor_msgs/msg/Image"](
        header=make_header(stamp_ns, frame_id, store), height=height, width=width, encoding=encoding,
        is_bigendian=0, step=width * channels, data=np.array(pixels).reshape(-1))  # own copy


def compressed_to_rgb(msg, *, topic: str = "") -> np.ndarray:
    """A jpeg or png sensor_msgs/CompressedImage as RGB uint8 (H, W, 3).

    `format` is image_transport's ("jpeg", "png", or "rgb8; jpeg compressed bgr8"); the compressed
    payload is BGR unless the format says "compressed rgb8".
    """
    fmt = msg.format.lower()
    where = f"topic {topic}" if topic else f"compressed image in frame {msg.header.frame_id!r}"
    if "compresseddepth" in fmt.replace(" ", "") or not any(k in fmt for k in ("jpeg", "jpg", "png")):
        raise RosMsgError(f"{where}: unsupported CompressedImage format {msg.format!r} (jpeg or png only)")
    data = np.asarray(msg.data, dtype=np.uint8).reshape(-1)
    width, height = compressed_size(msg, topic=topic)   # refuses a huge declared size before decoding
    bgr = cv2.imdecode(data, cv2.IMREAD_COLOR)
    if bgr is None:
        raise RosMsgError(f"{where}: {msg.format!r} data ({len(msg.data)} bytes) does not decode")
    if bgr.shape[:2] != (height, width):
        raise RosMsgError(f"{where}: decoded {bgr.shape[1]}x{bgr.shape[0]} but the header says {width}x{height}")
    if "compressed rgb8" in fmt:
        return bgr
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_JPEG_SOF = {0xC0, 0xC1, 0xC2, 0xC3, 0xC5, 0xC6, 0xC7, 0xC9, 0xCA, 0xCB, 0xCD, 0xCE, 0xCF}


def compressed_size(msg, *, topic: str = "") -> tuple[int, int]:
    """(width, height) a jpeg or png CompressedImage declares in its own header, read without decoding.

    Raises:
        RosMsgError: neither a png nor a jpeg header, or a side outside 1..MAX_IMAGE_SIDE; names the topic.
    """
    where = f"topic {topic}" if topic else f"compressed image in frame {msg.header.frame_id!r}"
    head = bytes(np.asarray(msg.data, dtype=np.uint8).reshape(-1)[:65536])
    size = _png_size(head) if head.startswith(_PNG_SIGNATURE) else _jpeg_size(head) if head[:2] == b"\xff\xd8" else None
    if size is None:
        raise RosMsgError(f"{where}: {msg.format!r} data ({len(msg.data)} bytes) does not decode: no readable png or jpeg header")
    width, height = size
    if not (0 < width <= MAX_IMAGE_SIDE and 0 < height <= MAX_IMAGE_SIDE):
        raise RosMsgError(f"{where}: declared size {width}x{height} is outside 1..{MAX_IMAGE_SIDE} px a side")
    return width, height


def _png_size(head: bytes) -> tuple[int, int] | None:
    if len(head) < 24 or head[12:16] != b"IHDR":
        return None
    return int.from_bytes(head[16:20], "big"), int.from_bytes(head[20:24], "big")


def _jpeg_size(head: bytes) -> tuple[int, int] | None:
    """Width and height of the first start-of-frame segment, walking the marker segments."""
    pos = 2
    while pos + 4 <= len(head):
        if head[pos] != 0xFF:
            return None
        marker = head[pos + 1]
        if marker == 0xFF:          # fill byte
            pos += 1
            continue
        if marker in (0x01, *range(0xD0, 0xD8)):   # markers without a length
            pos += 2
            continue
        length = int.from_bytes(head[pos + 2:pos + 4], "big")
        if marker in _JPEG_SOF:
            if pos + 9 > len(head):
                return None
            return int.from_bytes(head[pos + 7:pos + 9], "big"), int.from_bytes(head[pos + 5:pos + 7], "big")
        if length < 2:
            return None
        pos += 2 + length
    return None


def rgb_to_compressed(rgb: np.ndarray, stamp_ns: int, frame_id: str, *, fmt: str = "jpeg", quality: int = 95,
                      typestore: Typestore | None = None):
    """An RGB uint8 (H, W, 3) array as a sensor_msgs/CompressedImage ("jpeg" or "png"), as
    compressed_image_transport writes it (BGR payload, format "rgb8; jpeg compressed bgr8")."""
    rgb = np.asarray(rgb)
    if rgb.dtype != np.uint8 or rgb.ndim != 3 or rgb.shape[2] != 3:
        raise RosMsgError(f"image for frame {frame_id!r}: expected uint8 (H, W, 3) RGB, got {rgb.dtype} {rgb.shape}")
    if fmt not in ("jpeg", "png"):
        raise RosMsgError(f"image for frame {frame_id!r}: compressed format must be jpeg or png, not {fmt!r}")
    params = [cv2.IMWRITE_JPEG_QUALITY, int(quality)] if fmt == "jpeg" else []
    ok, buf = cv2.imencode(".jpg" if fmt == "jpeg" else ".png", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), params)
    if not ok:
        raise RosMsgError(f"image for frame {frame_id!r}: cv2 could not encode {fmt}")
    store = typestore or get_typestore()
    return store.types["sensor_msgs/msg/CompressedImage"](
        header=make_header(stamp_ns, frame_id, store), format=f"rgb8; {fmt} compressed bgr8", data=buf.reshape(-1))
