"""Raw CDR bytes -> a rosbags message: the one decode step of every transport that receives bytes.

rosbags' deserialiser raises whatever its generated code meets (IndexError, ValueError, struct.error,
UnicodeDecodeError, ...) on bytes that are not a message of the type; here each becomes a RosMsgError that
names the topic, the type and the size. Declared sequence lengths are bounded by the bytes present
(numpy views of the buffer), so a bad length prefix costs no allocation.
"""
from __future__ import annotations

from rosbags.typesys.store import Typestore

from .errors import RosMsgError
from .typestore import get_typestore


def decode_cdr(raw: bytes | memoryview, msgtype: str, *, topic: str = "", typestore: Typestore | None = None):
    """The `msgtype` message serialised in `raw` (CDR with its 4-byte encapsulation header).

    Raises:
        RosMsgError: the bytes are not a `msgtype` message; names the topic.
    """
    store = typestore or get_typestore()
    where = f"topic {topic}" if topic else msgtype
    if len(raw) < 4 or raw[0] != 0 or raw[1] not in (0, 1):
        raise RosMsgError(f"{where}: {len(raw)} bytes are not CDR (encapsulation header {bytes(raw[:4]).hex() or 'missing'})")
    try:
        return store.deserialize_cdr(raw, msgtype)
    except Exception as exc:  # anything the generated deserialiser meets in bytes of another shape
        raise RosMsgError(f"{where}: cannot decode {len(raw)} bytes as {msgtype}: {type(exc).__name__}: {exc}") from None
