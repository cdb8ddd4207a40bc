"""The refiner as a ROS 2 node (rclpy): a thin shell over RefinerPipeline, nothing else.

Imported only where rclpy exists (a sourced ROS 2 install); `refiner` says how to run without it (DDS or
bags). Messages cross as serialized CDR both ways (`raw=True` subscriptions, `publish(bytes)`), so the
pipeline sees the same rosbags objects as on every other transport and no per-field conversion runs.

- Parameters: every field of RefinerConfig, declared in one place (`declare_config`), typically from
  config/refiner.yaml (`--ros-args --params-file`).
- QoS: images, masks and camera_info with `sensor_qos` (sensor_data by default: matches every camera
  driver), /tf_static latched (transient local), keypoints and upstream people reliable; outputs reliable.
- Topic names are relative (`cam0/image_raw`, `avatarpose/people`), so namespaces and remapping apply;
  /tf, /tf_static and /diagnostics stay global as tf2 and diagnostic_aggregator expect.
"""
from __future__ import annotations

import dataclasses
import logging
import os
import sys

import rclpy
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosidl_runtime_py.utilities import get_message

from avatarpose_core.rosmsg import get_typestore
from avatarpose_core.rosmsg.qos import default_qos_name
from avatarpose_core.rosmsg.typestore import DISTROS

from ..config import RefinerConfig
from ..errors import RefinerError
from ..exits import ExitStatus, live_losses, live_status
from ..pacing import FramePacer
from ..pipeline import RefinerPipeline
from ..topics import output_topics

log = logging.getLogger(__name__)
GLOBAL_TOPICS = {"/tf", "/tf_static", "/diagnostics"}
NODE_NAME = "avatarpose_refiner"


def rclpy_qos(name: str, depth: int | None = None) -> QoSProfile:
    """rclpy QoSProfile of one of our profile names (avatarpose_core.rosmsg.qos)."""
    reliable = name in ("reliable", "static")
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=depth or (1 if name == "static" else 5 if name == "sensor_data" else 10),
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if name == "static" else DurabilityPolicy.VOLATILE)


def ros_name(topic: str) -> str:
    """Relative ROS name of a pipeline topic ("/cam0/image_raw" -> "cam0/image_raw"), global ones kept."""
    return topic if topic in GLOBAL_TOPICS else topic.lstrip("/")


def declare_config(node: Node) -> RefinerConfig:
    """Declare every RefinerConfig field as a parameter (defaults from the dataclass) and read them back."""
    defaults = RefinerConfig()
    values = {}
    for f in dataclasses.fields(RefinerConfig):
        default = getattr(defaults, f.name)
        if isinstance(default, list):
            node.declare_parameter(f.name, Parameter.Type.STRING_ARRAY)
        else:
            node.declare_parameter(f.name, default)
        try:
            value = node.get_parameter(f.name).value
        except Exception:  # an array parameter left unset (uninitialised) reads as empty
            value = None
        values[f.name] = list(value or []) if isinstance(default, list) else value
    return RefinerConfig.from_dict(values, source=f"parameters of node {node.get_fully_qualified_name()}")


class RefinerNode(Node):
    """Subscriptions feed the pipeline (cheap, on the executor thread); the pipeline's worker publishes."""

    def __init__(self) -> None:
        super().__init__(NODE_NAME)
        self.config = declare_config(self)
        self.store = get_typestore(os.environ.get("ROS_DISTRO", "humble") if os.environ.get("ROS_DISTRO") in DISTROS
                                   else "humble")
        self._publishers = {}
        for out in output_topics(self.config).values():
            self._publishers[out.topic] = self.create_publisher(get_message(out.msgtype), ros_name(out.topic),
                                                                rclpy_qos(out.qos))
        self.pipeline = RefinerPipeline(self.config, self._publish, threaded=True, typestore=self.store)
        self.pipeline.outputs.pacer = FramePacer(self.config.output_spread)  # live: spread each window's outputs
        self._subscriptions = []
        for topic, msgtype in self.pipeline.subscriptions().items():
            qos = default_qos_name(topic, msgtype)
            qos = self.config.sensor_qos if qos == "sensor_data" else qos
            self._subscriptions.append(self.create_subscription(
                get_message(msgtype), ros_name(topic), self._callback(topic, msgtype),
                rclpy_qos(qos, depth=None if qos == "static" else self.config.queue_size), raw=True))
        self.pipeline.on_new_input = self._subscribe_body  # ROS4HRI bodies' topics carry their ids
        self.get_logger().info(f"cameras {', '.join(self.config.cameras)}, stage {self.config.stage}, window "
                               f"{self.config.window}/{self.config.stride}; subscribed to "
                               f"{len(self._subscriptions)} topics")

    def _subscribe_body(self, topic: str, msgtype: str) -> None:
        """Subscribe to a body's Skeleton2D topic the first time a tracked list names it (executor thread)."""
        self._subscriptions.append(self.create_subscription(
            get_message(msgtype), ros_name(topic), self._callback(topic, msgtype),
            rclpy_qos("reliable", depth=self.config.queue_size), raw=True))

    def _callback(self, topic: str, msgtype: str):
        def on_message(raw: bytes) -> None:
            self.pipeline.feed_cdr(topic, msgtype, raw, self.store)  # bytes that do not decode are counted there
        return on_message

    def _publish(self, topic: str, msgtype: str, stamp_ns: int, msg) -> None:
        self._publishers[topic].publish(bytes(self.store.serialize_cdr(msg, msgtype)))


def main(argv: list[str] | None = None) -> ExitStatus:
    """`ros2 run avatarpose_ros refiner [--ros-args ...]`. SIGINT and SIGTERM (rclpy's handlers) end it
    cleanly with 0, as any rclpy node; 3 when input or windows were lost, 1 on a configuration error."""
    from rclpy.executors import ExternalShutdownException

    rclpy.init(args=sys.argv if argv is None else [sys.argv[0], *argv])
    node = None
    try:
        node = RefinerNode()
        rclpy.spin(node)
    except RefinerError as exc:
        print(f"refiner: error: {exc}", file=sys.stderr)
        return ExitStatus.ERROR
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.pipeline.finish(timeout=30)
            node.pipeline.close()
            node.destroy_node()
        rclpy.try_shutdown()
    return live_status(live_losses(node.pipeline), log) if node is not None else ExitStatus.OK
