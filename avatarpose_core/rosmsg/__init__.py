"""ROS 2 messages of avatarpose: the only code that knows a message layout.

- `typestore`: rosbags typestores (humble, iron, jazzy, kilted) with our avatarpose_msgs types registered
  from the .msg files in msg_defs/avatarpose_msgs/msg.
- `bag`: crash-safe `BagWriter` and damage-tolerant `BagReader` for rosbag2 (MCAP, sqlite3), `qos` the
  profiles recorded per topic.
- `cdr`: `decode_cdr`, raw CDR bytes to a message (what the DDS transport and the fuzzer receive).
- `capture_bag`: `read_capture_bag`, a capture bag back as multi-view frames and ground truth.
- conversions between our in-memory types and ROS messages: `images`, `cameras` (CameraInfo + /tf_static),
  `people`, `keypoints`, and (import them from their modules: they load the body model package, hence
  torch) `markers` (skeleton MarkerArray) and `tf` (REP-155 body frames).
No rclpy here: messages are rosbags dataclasses, which serialise to the same CDR bytes as rclpy's.
"""

from .bag import BagMessage, BagReader, BagTopic, BagWriter
from .cameras import StaticTransforms, camera_to_camera_info, cameras_from_ros, cameras_to_tf_static, check_camera_info
from .capture_bag import CaptureBag, read_capture_bag
from .cdr import decode_cdr
from .errors import BagError, RosMsgError
from .header import make_header, stamp_ns
from .images import (
    MAX_IMAGE_SIDE,
    compressed_size,
    compressed_to_rgb,
    image_size,
    image_to_array,
    image_to_mask,
    image_to_rgb,
    mask_to_image,
    rgb_to_compressed,
    rgb_to_image,
)
from .keypoints import keypoints_from_msg, keypoints_to_msg, nonfinite_joints
from .people import people_from_msg, people_to_msg
from .typestore import get_typestore

__all__ = [
    "MAX_IMAGE_SIDE", "BagError", "BagMessage", "BagReader", "BagTopic", "BagWriter", "CaptureBag", "RosMsgError",
    "StaticTransforms", "camera_to_camera_info", "cameras_from_ros", "cameras_to_tf_static", "check_camera_info",
    "compressed_size", "compressed_to_rgb", "decode_cdr", "get_typestore", "image_size", "image_to_array",
    "image_to_mask", "image_to_rgb", "keypoints_from_msg", "keypoints_to_msg", "make_header", "mask_to_image",
    "nonfinite_joints", "people_from_msg", "people_to_msg", "read_capture_bag", "rgb_to_compressed", "rgb_to_image",
    "stamp_ns",
]
