"""Recover the intact messages of an MCAP file that rosbags refuses (truncated, no summary, bad footer).

A recorder killed mid-write leaves an MCAP without its summary and footer; rosbags then refuses the whole
file. Foxglove's independent `mcap` stream reader walks the records from the start instead: every complete
chunk before the damage is kept. The source offers the slice of rosbags' AnyReader API that BagReader uses.
The intact messages are held in memory (this is a recovery path, not the normal one).
"""

from __future__ import annotations

import logging
import struct
from collections.abc import Collection, Iterator
from pathlib import Path

from mcap.exceptions import EndOfFile, McapError
from mcap.opcode import Opcode
from mcap.records import Channel, Chunk, Message, Schema
from mcap.stream_reader import StreamReader, get_chunk_data_stream
from rosbags.interfaces import (
    Connection,
    ConnectionExtRosbag2,
    MessageDefinition,
    MessageDefinitionFormat,
    TopicInfo,
)
from rosbags.rosbag2.metadata import parse_qos
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from .errors import BagError

log = logging.getLogger(__name__)

_MAGIC = b"\x89MCAP0\r\n"


class SalvageSource:
    """The intact part of a damaged MCAP file, read with the `mcap` stream reader.

    Attributes:
        problem: what stopped the scan (e.g. "file ends inside a record at byte 1234 of 5678").
        message_count: messages recovered.

    Raises:
        BagError: the file is not MCAP at all, or holds no readable channel.
    """

    def __init__(self, path: Path):
        self.path = path
        self.problem = ""
        schemas: dict[int, Schema] = {}
        channels: dict[int, Channel] = {}
        self._messages: list[tuple[int, int, bytes]] = []  # (log_time, channel_id, data)
        with path.open("rb") as fh:
            if fh.read(len(_MAGIC)) != _MAGIC:
                raise BagError(f"{path} is not an MCAP file (bad magic bytes at its start)")
            size = fh.seek(0, 2)
            fh.seek(0)
            reader = StreamReader(fh, emit_chunks=True, record_size_limit=size)
            intact_to = len(_MAGIC)  # the file is sound up to this byte
            try:
                for record in reader.records:
                    for rec in _unchunk(record, path):
                        if isinstance(rec, Schema):
                            schemas[rec.id] = rec
                        elif isinstance(rec, Channel):
                            channels[rec.id] = rec
                        elif isinstance(rec, Message) and rec.channel_id in channels:
                            self._messages.append((rec.log_time, rec.channel_id, rec.data))
                    intact_to = fh.tell()
                self.problem = "no damage found by the stream reader"
            except EndOfFile:
                self.problem = f"the file ends inside the record after byte {intact_to}: truncated at {size} bytes"
            except (McapError, ValueError, KeyError, struct.error) as exc:
                self.problem = f"unreadable record after byte {intact_to} of {size}: {type(exc).__name__}: {exc}"
        if not channels:
            raise BagError(f"{path}: no readable channel in the MCAP file ({self.problem})")
        self._messages.sort(key=lambda m: m[0])  # stable: equal stamps keep file order
        self.message_count = len(self._messages)
        self._connections = {cid: _connection(ch, schemas.get(ch.schema_id), self) for cid, ch in channels.items()}
        self._typestore = get_typestore(Stores.EMPTY)
        for schema in schemas.values():
            if schema.encoding != "ros2msg":
                continue
            try:
                self._typestore.register(get_types_from_msg(schema.data.decode("utf-8"), schema.name))
            except Exception as exc:  # a damaged definition: its topics fail to decode, the others still read
                log.warning("%s: message definition of %s is unusable: %s", path, schema.name, exc)
        log.info("salvaged %d messages on %d channels from %s", self.message_count, len(channels), path)

    @property
    def topics(self) -> dict[str, TopicInfo]:
        counts: dict[int, int] = {}
        for _, cid, _ in self._messages:
            counts[cid] = counts.get(cid, 0) + 1
        out: dict[str, TopicInfo] = {}
        for cid, conn in self._connections.items():
            conn = conn._replace(msgcount=counts.get(cid, 0))
            prev = out.get(conn.topic)
            conns = [*(prev.connections if prev else []), conn]
            out[conn.topic] = TopicInfo(conn.msgtype, conn.msgdef, sum(c.msgcount for c in conns), conns)
        return out

    def messages(self, connections: Collection[Connection] = (), start: int | None = None,
                 stop: int | None = None) -> Iterator[tuple[Connection, int, bytes]]:
        ids = {c.id for c in connections} if connections else set(self._connections)
        lo = start if start is not None else -1
        hi = stop if stop is not None else 2**64
        for stamp, cid, data in self._messages:
            if cid in ids and lo <= stamp < hi:
                yield self._connections[cid], stamp, data

    def deserialize(self, raw: bytes, msgtype: str) -> object:
        return self._typestore.deserialize_cdr(raw, msgtype)

    def close(self) -> None:
        self._messages = []


def _unchunk(record: object, path: Path) -> list:
    """The records inside a chunk, up to the first damaged one (logged) if the chunk is cut short."""
    if not isinstance(record, Chunk):
        return [record]
    records: list = []
    try:
        stream, length = get_chunk_data_stream(record, validate_crc=True)
        while stream.count < length:
            opcode, size = stream.read1(), stream.read8()
            if opcode == Opcode.SCHEMA:
                records.append(Schema.read(stream))
            elif opcode == Opcode.CHANNEL:
                records.append(Channel.read(stream))
            elif opcode == Opcode.MESSAGE:
                msg = Message.read(stream, size)
                if len(msg.data) != size - 22:  # the stream gives short reads at its end
                    raise EndOfFile()
                records.append(msg)
            else:
                stream.read(size)
    except Exception as exc:  # bad compression, CRC mismatch, cut short: keep what parsed, go on
        log.warning("%s: chunk at log time %d..%d is damaged after %d records: %s", path,
                    record.message_start_time, record.message_end_time, len(records), type(exc).__name__)
    return records


def _connection(channel: Channel, schema: Schema | None, owner: object) -> Connection:
    msgdef = MessageDefinition(MessageDefinitionFormat.NONE, "")
    if schema is not None and schema.encoding == "ros2msg":
        msgdef = MessageDefinition(MessageDefinitionFormat.MSG, schema.data.decode("utf-8"))
    qos = parse_qos(channel.metadata["offered_qos_profiles"]) if channel.metadata.get("offered_qos_profiles") else []
    return Connection(
        id=channel.id,
        topic=channel.topic,
        msgtype=schema.name if schema is not None else "",
        msgdef=msgdef,
        digest="",
        msgcount=0,
        ext=ConnectionExtRosbag2(serialization_format=channel.message_encoding, offered_qos_profiles=qos),
        owner=owner,
    )


def resume_after(path: Path, topics: set[str], last_ns: int, given_at_last: set[tuple[str, int]],
                 start: int | None = None, stop: int | None = None):
    """Where rosbags gave up inside MCAP file `path` (a chunk that does not decompress): the messages of
    `topics` after the last one it gave (stamp `last_ns`; `given_at_last` holds (topic, stamp) given at it).

    Returns (the SalvageSource, its stream of (connection, stamp, raw)), or None if `path` is no
    salvageable MCAP.
    """
    if path.suffix != ".mcap":
        return None
    try:
        source = SalvageSource(path)
    except (BagError, OSError):
        return None
    connections = [c for t, info in source.topics.items() if t in topics for c in info.connections]
    stream = ((c, stamp, raw) for c, stamp, raw in source.messages(connections, start, stop)
              if stamp > last_ns or (stamp == last_ns and (c.topic, stamp) not in given_at_last))
    return source, stream
