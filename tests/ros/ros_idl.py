"""Independent cyclonedds types of the ROS 2 messages the DDS tests read, written by hand from the official
.msg definitions and rmw's naming (`pkg::msg::dds_::Name_`): none of the project's code, so the tests check
the wire against an encoding of their own.

Sources: rmw_dds_common/msg/{Gid,NodeEntitiesInfo,ParticipantEntitiesInfo}.msg (Gid `char[24] data` up to
Humble, `char[16] data` from Iron; ROS `char` is one octet), builtin_interfaces/msg/Time.msg,
std_msgs/msg/Header.msg, geometry_msgs/msg/{Point,Vector3,Quaternion,Transform,TransformStamped}.msg,
tf2_msgs/msg/TFMessage.msg and msg_defs/avatarpose_msgs/msg/SMPLPerson*.msg. (No `from __future__ import
annotations`: cyclonedds reads the field types at class creation.)
"""

from dataclasses import dataclass
from functools import lru_cache

from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import array, bounded_str, float32, float64, int32, sequence, uint8, uint32


@lru_cache(maxsize=None)
def participant_entities_info(gid_bytes: int) -> type:
    """rmw_dds_common/msg/ParticipantEntitiesInfo with a Gid of `gid_bytes` (24: Humble, 16: Iron and later)."""

    @dataclass
    class Gid(IdlStruct, typename="rmw_dds_common::msg::dds_::Gid_"):
        data: array[uint8, gid_bytes]

    @dataclass
    class NodeEntitiesInfo(IdlStruct, typename="rmw_dds_common::msg::dds_::NodeEntitiesInfo_"):
        node_namespace: bounded_str[256]
        node_name: bounded_str[256]
        reader_gid_seq: sequence[Gid]
        writer_gid_seq: sequence[Gid]

    @dataclass
    class ParticipantEntitiesInfo(IdlStruct, typename="rmw_dds_common::msg::dds_::ParticipantEntitiesInfo_"):
        gid: Gid
        node_entities_info_seq: sequence[NodeEntitiesInfo]

    return ParticipantEntitiesInfo


@dataclass
class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: int32
    nanosec: uint32


@dataclass
class Header(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    stamp: Time
    frame_id: str


@dataclass
class Point(IdlStruct, typename="geometry_msgs::msg::dds_::Point_"):
    x: float64
    y: float64
    z: float64


@dataclass
class SMPLPerson(IdlStruct, typename="avatarpose_msgs::msg::dds_::SMPLPerson_"):
    track_id: int32
    body_model: str
    betas: sequence[float32]
    global_orient: array[float32, 3]
    body_pose: array[float32, 69]
    transl: array[float32, 3]
    joint_set: str
    joints: sequence[Point]
    joint_confidence: sequence[float32]
    confidence: float32


@dataclass
class SMPLPersonArray(IdlStruct, typename="avatarpose_msgs::msg::dds_::SMPLPersonArray_"):
    header: Header
    people: sequence[SMPLPerson]


@dataclass
class Vector3(IdlStruct, typename="geometry_msgs::msg::dds_::Vector3_"):
    x: float64
    y: float64
    z: float64


@dataclass
class Quaternion(IdlStruct, typename="geometry_msgs::msg::dds_::Quaternion_"):
    x: float64
    y: float64
    z: float64
    w: float64


@dataclass
class Transform(IdlStruct, typename="geometry_msgs::msg::dds_::Transform_"):
    translation: Vector3
    rotation: Quaternion


@dataclass
class TransformStamped(IdlStruct, typename="geometry_msgs::msg::dds_::TransformStamped_"):
    header: Header
    child_frame_id: str
    transform: Transform


@dataclass
class TFMessage(IdlStruct, typename="tf2_msgs::msg::dds_::TFMessage_"):
    transforms: sequence[TransformStamped]


def stamp_ns(header: Header) -> int:
    return header.stamp.sec * 1_000_000_000 + header.stamp.nanosec
