"""A minimal ROS 2-compatible node on plain DDS (cyclonedds), without ROS: publish and subscribe by ROS
topic name and type, messages as rosbags objects.

`DdsNode` is a minimal node: a participant, publishers and subscriptions by ROS topic name and type,
messages as rosbags objects. Received samples are taken on one reader thread (never in DDS listener
callbacks, where cyclonedds warns of deadlocks) and handed to the subscriber's callback; the refiner's
callbacks only queue work for the pipeline's worker.

The node announces itself on `ros_discovery_info` (`dds_graph`), so ROS tools show it and its endpoints.
Samples carry the publish time as their DDS source timestamp, as rmw's do.

Network: cyclonedds' own configuration (CYCLONEDDS_URI). `loopback=True` confines the node to 127.0.0.1
(no multicast) for tests and single-machine use. Light to import (no torch): the play and listen tools
start fast.
"""
from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable

from cyclonedds.core import ReadCondition, SampleState, ViewState, InstanceState, WaitSet
from cyclonedds.domain import Domain, DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration

from avatarpose_core.rosmsg import get_typestore
from avatarpose_core.rosmsg.qos import default_qos_name

from ..errors import RefinerError
from .dds_graph import GraphPublisher
from .dds_wire import LOOPBACK_XML, carrier_type, dds_topic_name, endpoint_qos, participant_qos

log = logging.getLogger(__name__)


class DdsNode:
    """Publish and subscribe ROS 2 messages (rosbags objects) over DDS on `domain` as ROS node `name`.

    Raises:
        RefinerError: DDS cannot start (bad domain id, configuration), a type is unknown, or `name` /
            `namespace` is not a valid ROS node name / namespace.
    """

    def __init__(self, domain: int = 0, *, loopback: bool = False, typestore=None, distro_hashes: bool = True,
                 name: str = "avatarpose_dds", namespace: str = "/"):
        self.store = typestore or get_typestore()
        self.distro_hashes = distro_hashes
        try:
            self._domain = Domain(domain, LOOPBACK_XML) if loopback else None
            self.participant = DomainParticipant(domain, qos=participant_qos())
        except Exception as exc:
            raise RefinerError(f"DDS domain {domain}: cannot start a participant: {exc}") from exc
        self.domain = domain
        self._topics: dict[str, Topic] = {}
        self._writers: dict[str, tuple[DataWriter, str]] = {}
        self._readers: list[tuple[DataReader, str, str, Callable, ReadCondition]] = []
        self._waitset = WaitSet(self.participant)
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.decode_errors = 0
        self.graph = GraphPublisher(self.participant, self.store, name, namespace)
        self._announce()

    def _typehash(self, msgtype: str) -> str | None:
        try:
            return self.store.hash_rihs01(msgtype)
        except Exception:  # types of distros without hashes
            return None

    def _topic(self, topic: str, msgtype: str) -> Topic:
        if msgtype not in self.store.types:
            raise RefinerError(f"topic {topic}: message type {msgtype} is not in the typestore")
        key = dds_topic_name(topic)
        if key not in self._topics:
            self._topics[key] = Topic(self.participant, key, carrier_type(msgtype, self.store))
        return self._topics[key]

    def _announce(self, present: bool = True) -> None:
        """Publish our node's endpoints on ros_discovery_info (as rmw does after every change)."""
        self.graph.update([r.guid for r, *_ in self._readers], [w.guid for w, _ in self._writers.values()],
                          present=present)

    def publisher(self, topic: str, msgtype: str, qos: str | None = None, depth: int | None = None) -> None:
        """Create the writer of `topic` (QoS profile name; default by topic and type; `depth` overrides the
        profile's history depth: what the writer keeps for retransmission)."""
        qos = qos or default_qos_name(topic, msgtype)
        writer = DataWriter(self.participant, self._topic(topic, msgtype),
                            qos=endpoint_qos(qos, self._typehash(msgtype), depth))
        self._writers[topic] = (writer, msgtype)
        self._announce()

    def publish(self, topic: str, msg, stamp_ns: int | None = None) -> None:
        """Write `msg`; its DDS source timestamp is the publish time unless `stamp_ns` is given."""
        writer, msgtype = self._writers[topic]
        raw = self.store.serialize_cdr(msg, msgtype)
        writer.write(carrier_type(msgtype, self.store).of(raw), timestamp=stamp_ns)

    def publish_raw(self, topic: str, raw: bytes, stamp_ns: int | None = None) -> None:
        writer, msgtype = self._writers[topic]
        writer.write(carrier_type(msgtype, self.store).of(raw), timestamp=stamp_ns)

    def matched_subscribers(self, topic: str) -> int:
        return len(self._writers[topic][0].get_matched_subscriptions())

    def matched_publishers(self, topic: str) -> int:
        """Publishers matched by our readers of `topic`."""
        return sum(len(r.get_matched_publications()) for r, t, *_ in self._readers if t == topic)

    def subscribe(self, topic: str, msgtype: str, callback: Callable[[str, object], None], qos: str | None = None,
                  depth: int | None = None, *, raw: bool = False) -> None:
        """Call `callback(topic, msg)` (on the reader thread) for every message of `topic`; with `raw`,
        `callback(topic, cdr_bytes)` undecoded (the refiner decodes through RefinerPipeline.feed_cdr)."""
        qos = qos or default_qos_name(topic, msgtype)
        reader = DataReader(self.participant, self._topic(topic, msgtype),
                            qos=endpoint_qos(qos, self._typehash(msgtype), depth))
        condition = ReadCondition(reader, SampleState.Any | ViewState.Any | InstanceState.Any)
        self._waitset.attach(condition)
        self._readers.append((reader, topic, msgtype if not raw else None, callback, condition))
        self._announce()

    def spin(self) -> None:
        """Start the reader thread (returns at once)."""
        if self._thread is None:
            self._thread = threading.Thread(target=self._loop, name=f"dds-{self.domain}", daemon=True)
            self._thread.start()

    def _loop(self) -> None:
        while not self._stop.is_set():
            self._waitset.wait(duration(milliseconds=50))
            for reader, topic, msgtype, callback, _ in self._readers:
                for sample in reader.take(64):
                    if not hasattr(sample, "data"):
                        continue  # an invalid sample (instance state change)
                    if msgtype is None:  # a raw subscription: the callback decodes
                        msg = sample.data
                    else:
                        try:
                            msg = self.store.deserialize_cdr(sample.data, msgtype)
                        except Exception as exc:
                            self.decode_errors += 1
                            log.warning("topic %s: cannot decode a %s sample (%d bytes): %s", topic, msgtype,
                                        len(sample.data), exc)
                            continue
                    try:
                        callback(topic, msg)
                    except Exception:
                        log.exception("topic %s: subscriber callback failed", topic)

    def stop(self) -> None:
        """Stop taking input (the reader thread); writers keep working."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5)
            self._thread = None

    def flush(self, timeout: float) -> bool:
        """Wait up to `timeout` seconds in all until every matched reliable reader acknowledged everything
        written; True when they all did."""
        deadline = time.monotonic() + timeout
        acked = True
        for writer in [w for w, _ in self._writers.values()] + [self.graph.writer]:
            acked &= wait_for_acks(writer, max(0.0, deadline - time.monotonic()))
        return acked

    def close(self) -> None:
        """Stop, and withdraw the node from the ROS graph (our endpoints go with the participant)."""
        self.stop()
        self._announce(present=False)
        wait_for_acks(self.graph.writer, 0.5)


def wait_for_acks(writer: DataWriter, timeout: float) -> bool:
    """`writer.wait_for_acks` for `timeout` seconds: True when every matched reliable reader acknowledged
    everything written. cyclonedds 11.0.1 raises AttributeError instead of returning False on a timeout
    (it looks DDS_RETCODE_TIMEOUT up on the wrong class); that reads as False here."""
    try:
        return bool(writer.wait_for_acks(int(timeout * 1e9)))
    except AttributeError:
        return False
