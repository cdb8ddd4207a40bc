"""Plain-DDS transport (cyclonedds), wire-compatible with ROS 2: the refiner on live topics without ROS.

The pipeline's inputs are subscriptions of a `DdsNode` (images and camera_info with the sensor_data
profile, /tf_static latched, the rest reliable), its outputs the node's publishers. DDS callbacks only
hand messages to the pipeline; the work runs on the pipeline's worker thread, which spreads each window's
outputs over `output_spread` frame periods (`pacing`). The node is ROS node `avatarpose_refiner` on
ros_discovery_info. At the end: input stops, the last window is processed and published, the writers
are flushed (acknowledged by every reliable reader, bounded), then the node closes.
"""
from __future__ import annotations

import logging
import os
import time

from avatarpose_core.rosmsg import get_typestore
from avatarpose_core.rosmsg.qos import QOS_PROFILES, default_qos_name

from ..config import RefinerConfig
from ..errors import RefinerError
from ..exits import ExitStatus, live_losses, live_status
from ..pacing import FramePacer
from ..pipeline import RefinerPipeline
from ..topics import output_topics
from .dds_node import DdsNode

log = logging.getLogger(__name__)

NODE_NAME = "avatarpose_refiner"  # as the rclpy node
MAX_WRITER_DEPTH = 64  # history of the output writers: the window, within reason (images on the overlay)
FLUSH_TIMEOUT_S = 5.0  # at the end, how long the writers may wait for reliable readers' acknowledgements


def run_dds(config: RefinerConfig, *, domain: int | None = None, duration: float | None = None,
            loopback: bool = False, idle_exit: float | None = None) -> ExitStatus:
    """The refiner live on DDS until Ctrl-C (or SIGTERM), `duration` seconds, or `idle_exit` seconds without
    input after the first message. Returns the exit status: 0, or 3 when input or windows were lost."""
    domain = int(os.environ.get("ROS_DOMAIN_ID", 0)) if domain is None else domain
    if not config.cameras:
        raise RefinerError("--dds needs the camera namespaces: --cameras cam0,cam1,... (or `cameras` in --config)")
    node = DdsNode(domain, loopback=loopback, typestore=get_typestore(config.ros_distro), name=NODE_NAME)
    for out in output_topics(config).values():  # a whole window (up to 64 frames) kept for retransmission
        node.publisher(out.topic, out.msgtype, out.qos,
                       depth=max(QOS_PROFILES[out.qos].depth, min(config.window, MAX_WRITER_DEPTH)))
    # the source timestamp is the publish time, as rmw's; the header stamp stays the input frame's
    pipeline = RefinerPipeline(config, lambda topic, _type, _stamp, msg: node.publish(topic, msg),
                               threaded=True, block=False, typestore=node.store)
    pipeline.outputs.pacer = FramePacer(config.output_spread)
    last_input = [0.0]

    def on_message(topic: str, raw: bytes, msgtype: str) -> None:
        last_input[0] = time.monotonic()
        pipeline.feed_cdr(topic, msgtype, raw, node.store)  # bytes that do not decode are counted there

    for topic, msgtype in pipeline.subscriptions().items():
        qos = default_qos_name(topic, msgtype)
        qos = config.sensor_qos if qos == "sensor_data" else qos
        node.subscribe(topic, msgtype, lambda t, raw, m=msgtype: on_message(t, raw, m), qos=qos,
                       depth=max(config.queue_size, 10), raw=True)
    pipeline.on_new_input = lambda topic, msgtype: node.subscribe(  # ROS4HRI bodies, as their ids appear
        topic, msgtype, lambda t, raw, m=msgtype: on_message(t, raw, m), qos="reliable",
        depth=max(config.queue_size, 10), raw=True)
    node.spin()
    log.info("refiner on DDS domain %d: cameras %s, stage %s; outputs %s", domain, ", ".join(config.cameras),
             config.stage, ", ".join(t.topic for t in output_topics(config).values()))
    start = time.monotonic()
    people_topic, subscribers = output_topics(config)["people"].topic, 0
    try:
        while duration is None or time.monotonic() - start < duration:
            time.sleep(0.05)
            if (matched := node.matched_subscribers(people_topic)) != subscribers:
                subscribers = matched
                log.info("%s: %d subscriber(s) matched", people_topic, matched)
            if pipeline.worker.error is not None:
                raise pipeline.worker.error
            if idle_exit is not None and last_input[0] and time.monotonic() - last_input[0] > idle_exit:
                log.info("no input for %.1f s: finishing", idle_exit)
                break
    except KeyboardInterrupt:
        log.info("interrupted")
    finally:
        node.stop()  # no more input; the writers stay up for the last outputs
        try:
            pipeline.finish(timeout=30)
        finally:
            if not node.flush(FLUSH_TIMEOUT_S):
                log.warning("not every reliable subscriber acknowledged the last outputs within %.0f s",
                            FLUSH_TIMEOUT_S)
            node.close()
            pipeline.close()
            _log_timings(pipeline)
    return live_status(live_losses(pipeline, node.decode_errors), log)


def _log_timings(pipeline: RefinerPipeline) -> None:
    windows = pipeline.stats.windows
    if windows:
        lat = sorted(w.latency_s for w in windows)
        log.info("%d frames in %d windows; per-window latency p50 %.1f ms, max %.1f ms; %d windows dropped",
                 pipeline.stats.published, len(windows), 1e3 * lat[len(lat) // 2], 1e3 * lat[-1],
                 pipeline.worker.dropped)
