"""The error raised by avatarpose_core.rosmsg: a message or bag that cannot be converted or read."""


class RosMsgError(ValueError):
    """A ROS message, message definition or bag is unusable; the text names the topic or file at fault."""


class BagError(RosMsgError):
    """A rosbag2 bag cannot be written or read; the text names the bag or storage file and the problem."""
