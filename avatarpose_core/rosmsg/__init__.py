"""ROS 2 messages of avatarpose: the only code that knows a message layout.

- `typestore`: rosbags typestores (humble, iron, jazzy, kilted) with our avatarpose_msgs types registered
  from the .msg files in msg_defs/avatarpose_msgs/msg.
- `bag`: crash-safe `BagWriter` and damage-tolerant `BagReader` for rosbag2 (MCAP, sqlite3).
- conversions between our in-memory types and ROS messages: `images`, `cameras`, `people`, `keypoints`,
  `markers`, `tf`.
No rclpy here: messages are rosbags dataclasses, which serialise to the same CDR bytes as rclpy's.
"""

from .bag import BagMessage, BagReader, BagTopic, BagWriter
from .errors import BagError, RosMsgError
from .typestore import get_typestore

__all__ = ["BagError", "BagMessage", "BagReader", "BagTopic", "BagWriter", "RosMsgError", "get_typestore"]
