"""ROS 2 on the wire through plain DDS: topic and type names, QoS, user data and CDR carriers.

What a ROS 2 node puts on DDS (rmw_cyclonedds), and so what we put there:
- topic `/cam0/image_raw` is DDS topic `rt/cam0/image_raw`; type `sensor_msgs/msg/Image` is
  `sensor_msgs::msg::dds_::Image_`; topics are unkeyed; the representation is XCDR1;
- endpoints carry user_data `typehash=RIHS01_<hex>;` (Iron and later; rosbags' `hash_rihs01`),
  participants `enclave=/;`.
The sample bytes are rosbags' CDR (`Typestore.serialize_cdr`, encapsulation header included), which is the
same CDR rclpy produces. A carrier class per type (generated from the typestore's
field definitions: the real layout) hands those bytes to cyclonedds unchanged and gives
received bytes back unparsed: no per-field Python objects on the DDS side (a 640x480 rgb8 image costs
~1 ms instead of ~50 ms through cyclonedds' own sequence<uint8> decoding). It overrides IdlStruct's
public `serialize`/`deserialize` hooks, which cyclonedds 11.0.1 (pinned) calls on write and take.
"""
from __future__ import annotations

import dataclasses
import types
from functools import lru_cache

from cyclonedds.core import Policy, Qos
from cyclonedds.idl import IdlStruct
from cyclonedds.idl import types as idl
from cyclonedds.util import duration
from rosbags.interfaces import Nodetype
from rosbags.typesys.store import Typestore

from avatarpose_core.rosmsg import get_typestore
from avatarpose_core.rosmsg.qos import QOS_PROFILES

INFINITE = duration(infinite=True)  # DDS_INFINITY

LOOPBACK_XML = """<?xml version="1.0" encoding="UTF-8"?>
<CycloneDDS xmlns="https://cdds.io/config">
  <Domain Id="any">
    <General>
      <Interfaces><NetworkInterface name="lo"/></Interfaces>
      <AllowMulticast>false</AllowMulticast>
      <MaxMessageSize>65500B</MaxMessageSize>
    </General>
    <Discovery>
      <Peers><Peer Address="127.0.0.1"/></Peers>
      <ParticipantIndex>auto</ParticipantIndex>
      <MaxAutoParticipantIndex>50</MaxAutoParticipantIndex>
    </Discovery>
  </Domain>
</CycloneDDS>
"""


def dds_topic_name(ros_topic: str) -> str:
    """"/cam0/image_raw" -> "rt/cam0/image_raw"."""
    return "rt/" + ros_topic.lstrip("/")


def ros_topic_name(dds_topic: str) -> str:
    return "/" + dds_topic[3:] if dds_topic.startswith("rt/") else dds_topic


def dds_type_name(msgtype: str) -> str:
    """"sensor_msgs/msg/Image" -> "sensor_msgs::msg::dds_::Image_"."""
    package, kind, name = msgtype.split("/")
    return f"{package}::{kind}::dds_::{name}_"


def _of(cls, raw: bytes):
    sample = cls.__new__(cls)
    object.__setattr__(sample, "data", bytes(raw))
    return sample


def _serialize(self, buffer=None, endianness=None, use_version_2=None) -> bytes:
    return self.data


def _deserialize(cls, data, has_header: bool = True, use_version_2=None):
    return cls.of(data)


def _deserialize_key(cls, data, has_header: bool = True, use_version_2=None):
    return cls.of(b"")  # unkeyed topics: an invalid sample (writer gone) has no key to speak of


_BASE = {"bool": bool, "byte": idl.byte, "char": idl.uint8, "int8": idl.int8, "uint8": idl.uint8,
         "int16": idl.int16, "uint16": idl.uint16, "int32": idl.int32, "uint32": idl.uint32, "int64": idl.int64,
         "uint64": idl.uint64, "float32": idl.float32, "float64": idl.float64}


@lru_cache(maxsize=None)
def _idl_struct(store: Typestore, msgtype: str, carrier: bool) -> type:
    """A cyclonedds IdlStruct with ROS `msgtype`'s fields (nested types generated alike), named as rmw names it.

    The carrier variant (the topic's type) keeps cyclonedds' type information and the C-side checks of the
    real layout, but its samples are their CDR bytes: `serialize`/`deserialize` pass bytes through.
    """
    typename = dds_type_name(msgtype)
    annotations = {name: _idl_field(store, desc) for name, desc in store.fielddefs[msgtype][1]}

    def body(ns: dict) -> None:
        ns["__annotations__"] = annotations
        if carrier:
            ns["of"] = classmethod(_of)
            ns["serialize"] = _serialize
            ns["deserialize"] = classmethod(_deserialize)
            ns["deserialize_key"] = classmethod(_deserialize_key)

    name = typename.rsplit("::", 1)[1] + ("carrier" if carrier else "")
    return dataclasses.dataclass(types.new_class(name, (IdlStruct,), {"typename": typename}, body))


def _idl_field(store: Typestore, desc):
    kind, spec = desc
    if kind == Nodetype.BASE:
        base, bound = spec
        if base in ("string", "wstring"):
            return idl.bounded_str[bound] if bound else str
        return _BASE[base]
    if kind == Nodetype.NAME:
        return _idl_struct(store, spec, False)
    sub, length = spec
    inner = _idl_field(store, sub)
    if kind == Nodetype.ARRAY:
        return idl.array[inner, length]
    return idl.sequence[inner, length] if length else idl.sequence[inner]


def carrier_type(msgtype: str, store: Typestore | None = None) -> type:
    """The cyclonedds type of ROS `msgtype` (the real layout, so discovery and cyclonedds' checks see the
    ROS 2 type) whose samples carry rosbags CDR bytes unchanged."""
    return _idl_struct(store or get_typestore(), msgtype, True)


def endpoint_qos(profile: str, typehash: str | None, depth: int | None = None) -> Qos:
    """cyclonedds QoS of a ROS 2 profile name ("sensor_data", "reliable", "static"), XCDR1, with the
    typehash user data ROS 2 (Iron+) puts on endpoints; `depth` overrides the profile's history depth.

    The details are rmw_cyclonedds' (`create_readwrite_qos`): autodispose off, reliable with an infinite
    max blocking time, automatic liveliness without a lease, and for transient local a durability service
    keeping the same history (cyclonedds serves late joiners from it).
    """
    ros = QOS_PROFILES[profile]
    reliable = ros.reliability.name == "RELIABLE"
    history = Policy.History.KeepLast(int(depth or ros.depth))
    policies = [
        Policy.WriterDataLifecycle(autodispose=False),
        Policy.Reliability.Reliable(max_blocking_time=INFINITE) if reliable else Policy.Reliability.BestEffort,
        history,
        Policy.Liveliness.Automatic(lease_duration=INFINITE),
        Policy.DataRepresentation(use_cdrv0_representation=True),
    ]
    if ros.durability.name == "TRANSIENT_LOCAL":
        policies += [Policy.Durability.TransientLocal,
                     Policy.DurabilityService(cleanup_delay=0, history=history, max_samples=-1, max_instances=-1,
                                              max_samples_per_instance=-1)]
    else:
        policies.append(Policy.Durability.Volatile)
    if typehash:
        policies.append(Policy.Userdata(data=f"typehash={typehash};".encode()))
    return Qos(*policies)


def participant_qos() -> Qos:
    return Qos(Policy.Userdata(data=b"enclave=/;"))
