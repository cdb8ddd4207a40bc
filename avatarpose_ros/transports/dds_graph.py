"""The ROS 2 graph on plain DDS: `ros_discovery_info`, which makes a node and its endpoints visible to ROS tools.

rmw (rmw_dds_common) publishes per participant one ParticipantEntitiesInfo: the participant's gid and,
per node, its namespace, name and the gids of its readers and writers. `ros2 node list` and `ros2 topic
info -v` join it with DDS discovery; without it ROS tools list our topics under an unknown node.
As rmw_cyclonedds does:
- a gid is the entity's 16-byte DDS GUID, zero-padded to the Gid's size (`char[24] data` up to Humble,
  `char[16] data` from Iron: the typestore's distro decides);
- the topic is `ros_discovery_info` (no `rt/` prefix), reliable, transient local, keep last 1, written
  again whenever the node's endpoints change, and once without the node when it goes.
"""
from __future__ import annotations

import re
import uuid

import numpy as np
from cyclonedds.domain import DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.topic import Topic
from rosbags.typesys.store import Typestore

from ..errors import RefinerError
from .dds_wire import carrier_type, endpoint_qos

GRAPH_TOPIC = "ros_discovery_info"
GRAPH_TYPE = "rmw_dds_common/msg/ParticipantEntitiesInfo"
GID_TYPE = "rmw_dds_common/msg/Gid"

_NODE_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
_NAMESPACE = re.compile(r"/|(/[A-Za-z_][A-Za-z0-9_]*)+")


def gid_size(store: Typestore) -> int:
    """Bytes of rmw_dds_common's Gid in `store`'s distro (24 up to Humble, 16 from Iron)."""
    _name, (_kind, (_element, size)) = store.fielddefs[GID_TYPE][1][0]  # ("data", (ARRAY, (char, N)))
    return int(size)


def gid(store: Typestore, guid: uuid.UUID):
    """The Gid message of a DDS entity: its GUID bytes, zero-padded as rmw_cyclonedds does."""
    size = gid_size(store)
    data = np.zeros(size, dtype=np.uint8)
    data[:16] = np.frombuffer(guid.bytes, dtype=np.uint8)[:size]
    return store.types[GID_TYPE](data=data)


def check_node_name(name: str, namespace: str) -> None:
    """Refuse what ROS would refuse as a node name or namespace (rmw_validate_node_name/namespace)."""
    if not _NODE_NAME.fullmatch(name) or len(name) > 255:
        raise RefinerError(f"ROS node name {name!r}: letters, digits and underscores, not starting with a digit")
    if not _NAMESPACE.fullmatch(namespace):
        raise RefinerError(f"ROS namespace {namespace!r}: absolute (\"/\" or \"/a/b\"), letters, digits, underscores")


class GraphPublisher:
    """Announce one ROS node of `participant` on ros_discovery_info; `update` after endpoints change."""

    def __init__(self, participant: DomainParticipant, store: Typestore, name: str, namespace: str = "/"):
        check_node_name(name, namespace)
        self.participant, self.store, self.name, self.namespace = participant, store, name, namespace
        try:
            typehash = store.hash_rihs01(GRAPH_TYPE)
        except Exception:  # distros without type hashes
            typehash = None
        self._topic = Topic(participant, GRAPH_TOPIC, carrier_type(GRAPH_TYPE, store))
        self.writer = DataWriter(participant, self._topic, qos=endpoint_qos("static", typehash))

    def message(self, readers: list[uuid.UUID], writers: list[uuid.UUID], *, present: bool = True):
        """The ParticipantEntitiesInfo of our participant with the node (or, `present=False`, without it)."""
        T = self.store.types
        nodes = [T["rmw_dds_common/msg/NodeEntitiesInfo"](
            node_namespace=self.namespace, node_name=self.name,
            reader_gid_seq=[gid(self.store, g) for g in readers],
            writer_gid_seq=[gid(self.store, g) for g in writers])] if present else []
        return T[GRAPH_TYPE](gid=gid(self.store, self.participant.guid), node_entities_info_seq=nodes)

    def update(self, readers: list[uuid.UUID], writers: list[uuid.UUID], *, present: bool = True) -> None:
        raw = self.store.serialize_cdr(self.message(readers, writers, present=present), GRAPH_TYPE)
        self.writer.write(carrier_type(GRAPH_TYPE, self.store).of(raw))
