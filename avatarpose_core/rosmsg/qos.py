"""ROS 2 QoS profiles recorded with each bag topic, so `ros2 bag play` offers what a live publisher would.

An empty profile list replays as reliable, which a best-effort camera subscriber still matches but a
late-joining /tf_static subscriber would miss: every topic gets a real profile.
"""

from __future__ import annotations

from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

_DEFAULT_TIME = QosTime(0, 0)  # rmw "default": no deadline, infinite lifespan and lease


def _profile(depth: int, reliability: QosReliability, durability: QosDurability) -> Qos:
    return Qos(
        history=QosHistory.KEEP_LAST,
        depth=depth,
        reliability=reliability,
        durability=durability,
        deadline=_DEFAULT_TIME,
        lifespan=_DEFAULT_TIME,
        liveliness=QosLiveliness.AUTOMATIC,
        liveliness_lease_duration=_DEFAULT_TIME,
        avoid_ros_namespace_conventions=False,
    )


QOS_PROFILES: dict[str, Qos] = {
    # rclpy qos_profile_sensor_data: what camera drivers publish images and camera_info with.
    "sensor_data": _profile(5, QosReliability.BEST_EFFORT, QosDurability.VOLATILE),
    # rclpy default profile: results (people, keypoints, markers).
    "reliable": _profile(10, QosReliability.RELIABLE, QosDurability.VOLATILE),
    # tf2_ros StaticTransformBroadcaster: latched, so late subscribers still get every transform.
    "static": _profile(1, QosReliability.RELIABLE, QosDurability.TRANSIENT_LOCAL),
}

_SENSOR_TYPES = {"sensor_msgs/msg/Image", "sensor_msgs/msg/CompressedImage", "sensor_msgs/msg/CameraInfo"}


def default_qos_name(topic: str, msgtype: str) -> str:
    """The profile name a topic gets when none is given: static for /tf_static, sensor_data for camera
    streams, reliable for everything else."""
    if topic.rstrip("/").endswith("tf_static"):
        return "static"
    if msgtype in _SENSOR_TYPES:
        return "sensor_data"
    return "reliable"


def qos_name_of(profile: Qos) -> str | None:
    """The name of `profile` in QOS_PROFILES, or None if it is none of ours."""
    return next((name for name, known in QOS_PROFILES.items() if known == profile), None)
