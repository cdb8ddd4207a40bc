"""The topics the refiner publishes, by role; light to import (the listen tool uses it)."""
from __future__ import annotations

from dataclasses import dataclass

from .config import RefinerConfig

DIAGNOSTICS_TOPIC = "/diagnostics"
TF_TOPIC = "/tf"


@dataclass(frozen=True)
class OutputTopic:
    topic: str
    msgtype: str
    qos: str  # a name of avatarpose_core.rosmsg.qos.QOS_PROFILES


def output_topics(config: RefinerConfig) -> dict[str, OutputTopic]:
    """The topics the refiner publishes with `config`, by role ("people", "markers", "tf", "overlay", "diagnostics")."""
    topics = {
        "people": OutputTopic(config.output("people"), "avatarpose_msgs/msg/SMPLPersonArray", "reliable"),
        "markers": OutputTopic(config.output("markers"), "visualization_msgs/msg/MarkerArray", "reliable"),
        "diagnostics": OutputTopic(DIAGNOSTICS_TOPIC, "diagnostic_msgs/msg/DiagnosticArray", "reliable"),
    }
    if config.publish_tf:
        topics["tf"] = OutputTopic(TF_TOPIC, "tf2_msgs/msg/TFMessage", "reliable")
    if config.overlay_camera and config.use_images:
        topics["overlay"] = OutputTopic(config.output("overlay"), "sensor_msgs/msg/Image", "reliable")
    return topics
