"""Plain-DDS transport (cyclonedds), wire-compatible with ROS 2: the refiner on live topics without ROS.

The pipeline's inputs are subscriptions of a `DdsNode` (images and camera_info with the sensor_data
profile, /tf_static latched, the rest reliable), its outputs the node's publishers. DDS callbacks only
hand messages to the pipeline; the work runs on the pipeline's worker thread.
"""
from __future__ import annotations

import logging
import os
import time

from avatarpose_core.rosmsg.qos import default_qos_name

from ..config import RefinerConfig
from ..errors import RefinerError
from ..pipeline import RefinerPipeline
from ..topics import output_topics
from .dds_node import DdsNode

log = logging.getLogger(__name__)


def run_dds(config: RefinerConfig, *, domain: int | None = None, duration: float | None = None,
            loopback: bool = False, idle_exit: float | None = None) -> int:
    """The refiner live on DDS until Ctrl-C, `duration` seconds, or `idle_exit` seconds without input after
    the first message. Returns the process exit code."""
    domain = int(os.environ.get("ROS_DOMAIN_ID", 0)) if domain is None else domain
    if not config.cameras:
        raise RefinerError("--dds needs the camera namespaces: --cameras cam0,cam1,... (or `cameras` in --config)")
    node = DdsNode(domain, loopback=loopback)
    for out in output_topics(config).values():
        node.publisher(out.topic, out.msgtype, out.qos)
    pipeline = RefinerPipeline(config, lambda topic, _type, stamp, msg: node.publish(topic, msg, stamp),
                               threaded=True, block=False, typestore=node.store)
    last_input = [0.0]

    def on_message(topic: str, raw: bytes, msgtype: str) -> None:
        last_input[0] = time.monotonic()
        pipeline.feed_cdr(topic, msgtype, raw, node.store)  # bytes that do not decode are counted there

    for topic, msgtype in pipeline.subscriptions().items():
        qos = default_qos_name(topic, msgtype)
        qos = config.sensor_qos if qos == "sensor_data" else qos
        node.subscribe(topic, msgtype, lambda t, raw, m=msgtype: on_message(t, raw, m), qos=qos,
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
        node.close()
        pipeline.finish(timeout=30)
        pipeline.close()
        _log_timings(pipeline)
    return 0


def _log_timings(pipeline: RefinerPipeline) -> None:
    windows = pipeline.stats.windows
    if windows:
        lat = sorted(w.latency_s for w in windows)
        log.info("%d frames in %d windows; per-window latency p50 %.1f ms, max %.1f ms; %d windows dropped",
                 pipeline.stats.published, len(windows), 1e3 * lat[len(lat) // 2], 1e3 * lat[-1],
                 pipeline.worker.dropped)
