"""ros_discovery_info on the wire: what `ros2 node list` / `ros2 topic info -v` read to name our nodes.

A plain DDS participant (cyclonedds, none of the project's code) decodes the ParticipantEntitiesInfo
samples with its own types written from the official rmw_dds_common .msg files (`ros_idl`) and checks them
against what DDS discovery itself says: the builtin DCPSPublication / DCPSSubscription topics.
"""
from __future__ import annotations

import subprocess
import sys
import time

import pytest

from ros_dds_ids import domain_id

pytest.importorskip("cyclonedds")

from cyclonedds.builtin import BuiltinDataReader, BuiltinTopicDcpsPublication, BuiltinTopicDcpsSubscription  # noqa: E402
from cyclonedds.core import Policy, Qos  # noqa: E402
from cyclonedds.domain import Domain, DomainParticipant  # noqa: E402
from cyclonedds.sub import DataReader  # noqa: E402
from cyclonedds.topic import Topic  # noqa: E402
from cyclonedds.util import duration  # noqa: E402

from ros_idl import participant_entities_info  # noqa: E402

INFINITE = duration(infinite=True)


class GraphProbe:
    """A plain DDS participant reading ros_discovery_info (as a late joiner) and the builtin endpoint topics."""

    def __init__(self, domain: int, gid_bytes: int, *, configure: bool = True):
        from avatarpose_ros.transports.dds_wire import LOOPBACK_XML  # the network settings the others use

        # on loopback like the refiner (in-process, its DdsNode configured the domain already)
        self.domain = Domain(domain, LOOPBACK_XML) if configure else None
        self.dp = DomainParticipant(domain)
        qos = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.Durability.TransientLocal,
                  Policy.History.KeepLast(1), Policy.DataRepresentation(use_cdrv0_representation=True))
        self.info = DataReader(self.dp, Topic(self.dp, "ros_discovery_info", participant_entities_info(gid_bytes)),
                               qos=qos)
        self.publications = BuiltinDataReader(self.dp, BuiltinTopicDcpsPublication)
        self.subscriptions = BuiltinDataReader(self.dp, BuiltinTopicDcpsSubscription)
        self.latest: dict[bytes, object] = {}  # participant gid -> newest ParticipantEntitiesInfo
        self.writers: dict[bytes, object] = {}  # endpoint GUID -> DcpsEndpoint
        self.readers: dict[bytes, object] = {}

    def poll(self) -> None:
        for sample in self.info.take(32):
            if hasattr(sample, "gid"):
                self.latest[bytes(sample.gid.data)] = sample
        for reader, known in ((self.publications, self.writers), (self.subscriptions, self.readers)):
            for ep in reader.take(64):
                if hasattr(ep, "key"):
                    known[ep.key.bytes] = ep

    def node(self, name: str):
        for info in self.latest.values():
            for node in info.node_entities_info_seq:
                if node.node_name == name:
                    return info, node
        return None, None

    def endpoints_of(self, participant: bytes) -> tuple[dict, dict]:
        """GUID -> endpoint of the participant's writers and readers as DDS discovery reports them."""
        mine = lambda eps: {k: e for k, e in eps.items() if e.participant_key.bytes == participant}  # noqa: E731
        return mine(self.writers), mine(self.readers)


def _wait_consistent(probe: GraphProbe, name: str, gid_bytes: int, timeout: float, min_readers: int = 1):
    """The node's newest info once it names >= min_readers readers and discovery has every endpoint it names."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        probe.poll()
        info, node = probe.node(name)
        if node is not None and len(node.reader_gid_seq) >= min_readers:
            participant = bytes(info.gid.data)[:16]
            writers, readers = probe.endpoints_of(participant)
            named = {bytes(g.data)[:16] for g in [*node.writer_gid_seq, *node.reader_gid_seq]}
            if named <= set(writers) | set(readers):
                return info, node, writers, readers
        time.sleep(0.05)
    raise AssertionError(f"no consistent ros_discovery_info for node {name!r} within {timeout} s: {probe.latest}")


def _check_gids(info, node, writers: dict, readers: dict, gid_bytes: int) -> None:
    """The node's gids are exactly its participant's DDS GUIDs (zero-padded), less the graph writer itself."""
    for g in [info.gid, *node.writer_gid_seq, *node.reader_gid_seq]:
        assert len(g.data) == gid_bytes and bytes(g.data)[16:] == bytes(gid_bytes - 16)
    graph_writers = {k for k, e in writers.items() if e.topic_name == "ros_discovery_info"}
    assert len(graph_writers) == 1
    assert {bytes(g.data)[:16] for g in node.writer_gid_seq} == set(writers) - graph_writers
    assert {bytes(g.data)[:16] for g in node.reader_gid_seq} == set(readers)


@pytest.mark.parametrize("distro, gid_bytes", [("humble", 24), ("jazzy", 16)])
def test_node_is_announced_with_the_guids_of_its_endpoints_and_withdrawn_on_close(loopback_env, distro, gid_bytes):
    from avatarpose_core.rosmsg import get_typestore
    from avatarpose_ros.transports.dds_node import DdsNode

    domain = domain_id(4 if distro == "humble" else 5)
    node = DdsNode(domain, loopback=True, typestore=get_typestore(distro), name="graph_probe", namespace="/studio")
    try:
        node.publisher("/avatarpose/people", "avatarpose_msgs/msg/SMPLPersonArray", "reliable")
        node.publisher("/tf_static", "tf2_msgs/msg/TFMessage", "static")
        node.subscribe("/cam0/keypoints", "avatarpose_msgs/msg/PersonKeypoints2DArray", lambda t, m: None)
        probe = GraphProbe(domain, gid_bytes, configure=False)  # a late joiner: served by transient local
        info, ros_node, writers, readers = _wait_consistent(probe, "graph_probe", gid_bytes, timeout=20)
        assert ros_node.node_namespace == "/studio"
        _check_gids(info, ros_node, writers, readers, gid_bytes)
        assert sorted(writers[bytes(g.data)[:16]].topic_name for g in ros_node.writer_gid_seq) == \
            ["rt/avatarpose/people", "rt/tf_static"]
        assert [readers[bytes(g.data)[:16]].topic_name for g in ros_node.reader_gid_seq] == ["rt/cam0/keypoints"]
        graph = next(e for e in writers.values() if e.topic_name == "ros_discovery_info")
        assert graph.type_name == "rmw_dds_common::msg::dds_::ParticipantEntitiesInfo_"
        assert graph.qos[Policy.Durability] == Policy.Durability.TransientLocal
        assert graph.qos[Policy.History] == Policy.History.KeepLast(1)
        people = next(e for e in writers.values() if e.topic_name == "rt/avatarpose/people")
        # rmw_cyclonedds' writers (create_readwrite_qos): autodispose off, infinite max blocking time
        for writer in (people, graph):
            assert writer.qos[Policy.Reliability] == Policy.Reliability.Reliable(max_blocking_time=INFINITE)
            assert writer.qos[Policy.WriterDataLifecycle] == Policy.WriterDataLifecycle(autodispose=False)
        participant = bytes(info.gid.data)
        node.close()
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline and probe.latest[participant].node_entities_info_seq:
            probe.poll()
            time.sleep(0.05)
        assert probe.latest[participant].node_entities_info_seq == []  # the node is withdrawn
    finally:
        node.close()


def test_refiner_on_dds_is_the_ros_node_avatarpose_refiner_with_all_its_endpoints(loopback_env):
    """The real `refiner --dds` process: its node, namespace and every reader/writer, as ROS tools see them."""
    domain = domain_id(6)
    refiner = subprocess.Popen([sys.executable, "-m", "avatarpose_ros.cli", "--dds", "--domain", str(domain),
                                "--loopback", "--cameras", "cam0,cam1", "--preset", "joints", "--duration", "90"],
                               env=loopback_env, stderr=subprocess.PIPE, text=True)
    probe = GraphProbe(domain, 24)
    try:
        # cam0, cam1: keypoints, image_raw, mask, camera_info each, and /tf_static
        info, node, writers, readers = _wait_consistent(probe, "avatarpose_refiner", 24, timeout=60, min_readers=9)
        assert refiner.poll() is None, refiner.stderr.read()
        assert node.node_namespace == "/"
        _check_gids(info, node, writers, readers, 24)
        topics = lambda eps, gids: sorted(eps[bytes(g.data)[:16]].topic_name for g in gids)  # noqa: E731
        assert topics(writers, node.writer_gid_seq) == sorted(
            ["rt/avatarpose/people", "rt/avatarpose/markers", "rt/avatarpose/overlay", "rt/diagnostics", "rt/tf"])
        assert topics(readers, node.reader_gid_seq) == sorted(
            [f"rt/{c}/{s}" for c in ("cam0", "cam1") for s in ("keypoints", "image_raw", "mask", "camera_info")]
            + ["rt/tf_static"])
        people = next(e for e in writers.values() if e.topic_name == "rt/avatarpose/people")
        assert people.qos[Policy.History] == Policy.History.KeepLast(16)  # a whole (default, 16-frame) window
        assert people.qos[Policy.WriterDataLifecycle] == Policy.WriterDataLifecycle(autodispose=False)
    finally:
        refiner.kill()
        refiner.wait(timeout=10)
