"""std_msgs/Header <-> (stamp_ns, frame_id): the one place that splits int nanoseconds into sec/nanosec."""

from __future__ import annotations

from numbers import Integral

from rosbags.typesys.store import Typestore

from .errors import RosMsgError
from .typestore import get_typestore


def make_header(stamp_ns: int, frame_id: str, typestore: Typestore | None = None):
    """A std_msgs/Header at `stamp_ns` (int nanoseconds since the epoch, >= 0) in `frame_id`."""
    if isinstance(stamp_ns, bool) or not isinstance(stamp_ns, Integral) or stamp_ns < 0:
        raise RosMsgError(f"header for frame {frame_id!r}: stamp must be int nanoseconds >= 0, got {stamp_ns!r}")
    T = (typestore or get_typestore()).types
    sec, nanosec = divmod(int(stamp_ns), 1_000_000_000)
    return T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec),
                                    frame_id=frame_id)


def stamp_ns(header) -> int:
    """The int nanoseconds of a std_msgs/Header (or of a builtin_interfaces/Time)."""
    stamp = getattr(header, "stamp", header)
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)
