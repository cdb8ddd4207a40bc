"""rosbag2 bags (MCAP or sqlite3) of our messages: a crash-safe writer and a reader that says what is damaged.

Bags are written with rosbags' rosbag2 Writer in metadata version 8 (Humble's rosbag2 cannot parse
version 9) with a real QoS profile per topic. Message definitions are embedded as ros2msg text, so
Foxglove's `mcap_ros2` decoder reads our custom types without this package.
"""

from __future__ import annotations

import logging
import signal
import struct
import threading
from collections import Counter
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from numbers import Integral
from pathlib import Path
from types import TracebackType
from typing import Any, Literal, NamedTuple

from rosbags.highlevel import AnyReader
from rosbags.interfaces import Qos
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys.store import Typestore

from .bag_losses import BagLosses, recorded_counts
from .errors import BagError
from .mcap_salvage import SalvageSource, resume_after
from .qos import QOS_PROFILES, default_qos_name
from .typestore import get_typestore

log = logging.getLogger(__name__)

StorageName = Literal["mcap", "sqlite3"]
QosName = Literal["sensor_data", "reliable", "static"]

_STORAGE_PLUGINS = {"mcap": StoragePlugin.MCAP, "sqlite3": StoragePlugin.SQLITE3}
_STORAGE_SUFFIXES = (".mcap", ".db3")


class BagWriter:
    """Write a new rosbag2 bag; closed properly even when the `with` body raises (Ctrl-C included).

    Usage:
        with BagWriter("out/bag", storage="mcap") as bag:
            bag.add_topic("/cam0/image_raw", "sensor_msgs/msg/Image", qos="sensor_data")
            bag.write("/cam0/image_raw", stamp_ns, image_msg)

    Args:
        path: the bag directory to create; must not exist (a bag is never overwritten).
        storage: "mcap" (default) or "sqlite3".
        typestore: the typestore that serialises messages; default `get_typestore("humble")`.

    Raises:
        BagError: path exists, unknown storage, unknown topic or type, unserialisable message.
    """

    def __init__(self, path: str | Path, *, storage: StorageName = "mcap", typestore: Typestore | None = None):
        self.path = Path(path)
        if storage not in _STORAGE_PLUGINS:
            raise BagError(f"bag {self.path}: unknown storage {storage!r}; use 'mcap' or 'sqlite3'")
        if self.path.exists():
            raise BagError(f"bag {self.path} exists already; not overwriting it")
        self.storage = storage
        self.typestore = typestore if typestore is not None else get_typestore("humble")
        self._writer: Writer | None = None
        self._topics: dict[str, tuple[Any, str]] = {}  # topic -> (rosbags Connection, msgtype)
        self.message_count = 0

    def open(self) -> BagWriter:
        """Create the bag directory and its storage file."""
        if self._writer is not None:
            raise BagError(f"bag {self.path} is already open")
        try:
            writer = Writer(self.path, version=8, storage_plugin=_STORAGE_PLUGINS[self.storage])
            writer.open()
        except Exception as exc:
            raise BagError(f"cannot create bag {self.path}: {exc}") from exc
        self._writer = writer
        return self

    def close(self) -> None:
        """Finish the storage file (MCAP summary / sqlite commit) and write metadata.yaml."""
        writer, self._writer = self._writer, None
        if writer is None:
            return
        try:
            writer.close()
        except Exception as exc:
            raise BagError(f"cannot finish bag {self.path}: {exc}") from exc

    def __enter__(self) -> BagWriter:
        return self.open()

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> Literal[False]:
        if exc_type is not None and self._writer is not None:
            log.warning("bag %s: closing after %s; keeping the %d messages written", self.path,
                        exc_type.__name__, self.message_count)
        self.close()
        return False

    @property
    def topics(self) -> dict[str, str]:
        """Topic -> message type of the topics added so far."""
        return {topic: msgtype for topic, (_, msgtype) in self._topics.items()}

    def add_topic(self, topic: str, msgtype: str, qos: QosName | None = None) -> None:
        """Declare a topic with its message type and QoS profile name (default by topic and type:
        "static" for /tf_static, "sensor_data" for images and camera_info, else "reliable")."""
        writer = self._require_open()
        if topic in self._topics:
            have = self._topics[topic][1]
            raise BagError(f"bag {self.path}: topic {topic} already added (type {have})")
        if msgtype not in self.typestore.types:
            raise BagError(f"bag {self.path}: topic {topic}: message type {msgtype!r} is not in the typestore")
        qos = qos if qos is not None else default_qos_name(topic, msgtype)
        if qos not in QOS_PROFILES:
            raise BagError(f"bag {self.path}: topic {topic}: unknown QoS {qos!r}; use one of {', '.join(QOS_PROFILES)}")
        try:
            connection = writer.add_connection(
                topic, msgtype, typestore=self.typestore, offered_qos_profiles=[QOS_PROFILES[qos]])
        except Exception as exc:
            raise BagError(f"bag {self.path}: cannot add topic {topic} ({msgtype}): {exc}") from exc
        self._topics[topic] = (connection, msgtype)

    def write(self, topic: str, stamp_ns: int, msg: object) -> None:
        """Serialise `msg` with the typestore and append it at `stamp_ns` (int nanoseconds, >= 0).

        A topic not yet added is added with the message's own type and the default QoS for it.
        """
        self._require_open()
        if isinstance(stamp_ns, bool) or not isinstance(stamp_ns, Integral) or stamp_ns < 0:
            raise BagError(f"bag {self.path}: topic {topic}: stamp must be int nanoseconds >= 0, got {stamp_ns!r}")
        stamp_ns = int(stamp_ns)
        if topic not in self._topics:
            msgtype = getattr(msg, "__msgtype__", None)
            if msgtype is None:
                raise BagError(f"bag {self.path}: topic {topic}: {type(msg).__name__} is not a ROS message")
            self.add_topic(topic, msgtype)
        connection, msgtype = self._topics[topic]
        if getattr(msg, "__msgtype__", msgtype) != msgtype:
            raise BagError(f"bag {self.path}: topic {topic} has type {msgtype}, got a {msg.__msgtype__}")
        try:
            data = self.typestore.serialize_cdr(msg, msgtype)
        except Exception as exc:
            raise BagError(f"bag {self.path}: topic {topic}: cannot serialise {msgtype}: {exc}") from exc
        with _interrupts_deferred():  # a Ctrl-C lands between records, never inside one
            self._writer.write(connection, stamp_ns, data)
        self.message_count += 1

    def _require_open(self) -> Writer:
        if self._writer is None:
            raise BagError(f"bag {self.path} is not open; use `with BagWriter(...) as bag:`")
        return self._writer


@contextmanager
def _interrupts_deferred() -> Iterator[None]:
    """Hold back SIGINT (Ctrl-C) until the block is done, then raise KeyboardInterrupt as usual.

    Only where Python's default handler is installed and we are in the main thread (the only place
    signal handlers run); a handler installed by the application (rclpy's, say) is left alone.
    """
    if threading.current_thread() is not threading.main_thread() or (
            signal.getsignal(signal.SIGINT) is not signal.default_int_handler):
        yield
        return
    caught: list[int] = []
    previous = signal.signal(signal.SIGINT, lambda signum, _frame: caught.append(signum))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
    if caught:
        raise KeyboardInterrupt


@dataclass(frozen=True)
class BagTopic:
    """One topic of a bag: its type, message count and the QoS profiles its publishers offered."""

    name: str
    msgtype: str
    count: int
    qos: list[Qos] = field(default_factory=list)


class BagMessage(NamedTuple):
    """One deserialised message, in bag time order."""

    topic: str
    msgtype: str
    stamp_ns: int
    msg: Any


class BagReader:
    """Read a rosbag2 bag (directory with metadata.yaml, or a bare .mcap / .db3 file) of any ROS 2 types.

    Usage:
        with BagReader("bag") as bag:
            bag.topics                       # {name: BagTopic}
            for topic, msgtype, stamp_ns, msg in bag.messages(["/cam0/image_raw"]): ...

    Damaged bags are read as far as they are intact: a missing metadata.yaml is rebuilt from the storage
    file, a truncated MCAP yields every complete chunk. `damage` then says what was wrong (None for a
    sound bag) and a warning is logged. Message types come from the definitions embedded in the bag;
    `typestore` (default our humble one) is used only for bags that embed none. Nothing is unpickled.

    Raises:
        BagError: the path is not a bag, or nothing in it is readable; names the file and the problem.
    """

    def __init__(self, path: str | Path, *, typestore: Typestore | None = None):
        self.path = Path(path)
        if not self.path.exists():
            raise BagError(f"bag {self.path} does not exist")
        self.typestore = typestore if typestore is not None else get_typestore("humble")
        self.damage: str | None = None
        self.losses = BagLosses()  # messages recorded in the bag but not read or not decoded, per topic
        self._reader: AnyReader | SalvageSource | None = None
        self._files: list[Path] = []

    # -- opening -------------------------------------------------------------------------------------
    def open(self) -> BagReader:
        """Open the bag, falling back to the storage files or to MCAP salvage where it is damaged."""
        if self._reader is not None:
            raise BagError(f"bag {self.path} is already open")
        metadata_problem = None  # why metadata.yaml could not be used, if it could not
        if self.path.is_dir():
            self._files = sorted(p for p in self.path.iterdir() if p.suffix in _STORAGE_SUFFIXES)
            if (self.path / "metadata.yaml").is_file():
                try:
                    self._reader = self._open_rosbags([self.path])
                    return self
                except BagError as exc:
                    if not self._files:
                        raise
                    metadata_problem = str(exc)
            elif self._files:
                metadata_problem = f"{self.path / 'metadata.yaml'} is missing"
            else:
                raise BagError(f"{self.path} is not a rosbag2 bag: no metadata.yaml and no .mcap or .db3 file in it")
        elif self.path.suffix in _STORAGE_SUFFIXES:
            self._files = [self.path]
        else:
            raise BagError(f"{self.path} is not a rosbag2 bag: expected a bag directory, .mcap or .db3 file")
        self._reader = self._open_files(self._files, metadata_problem)
        return self

    def _open_files(self, files: list[Path], metadata_problem: str | None) -> AnyReader | SalvageSource:
        """Read the storage files themselves; a damaged single MCAP is salvaged as far as it is intact."""
        try:
            reader = self._open_rosbags(files)
        except BagError as exc:
            if len(files) != 1 or files[0].suffix != ".mcap":
                raise
            salvage = SalvageSource(files[0])  # raises BagError if nothing at all is readable
            # The storage file is at fault; a bag-level error saying the same is not repeated.
            missing = metadata_problem if not (self.path / "metadata.yaml").is_file() else None
            self._note_damage(f"{exc} ({salvage.problem}); recovered the {salvage.message_count} "
                              f"messages before the damage", prefix=missing)
            self.losses.note_salvage(recorded_counts(self.path / "metadata.yaml") if self.path.is_dir() else {},
                                     {name: info.msgcount for name, info in salvage.topics.items()})
            return salvage
        if metadata_problem is not None:
            self._note_damage(f"read {', '.join(p.name for p in files)} directly", prefix=metadata_problem)
        return reader

    def _open_rosbags(self, paths: list[Path]) -> AnyReader:
        where = paths[0] if len(paths) == 1 else self.path
        try:
            reader = AnyReader(paths, default_typestore=self.typestore)
            reader.open()
        except Exception as exc:  # rosbags raises ReaderError, AnyReaderError, sqlite errors, OSError ...
            raise BagError(f"bag {where}: {exc}") from exc
        if bad := [c for c in reader.connections if isinstance(c.msgcount, bool) or not isinstance(c.msgcount, int)
                   or c.msgcount < 0]:
            reader.close()
            raise BagError(f"bag {where}: message_count of topic {bad[0].topic} is {bad[0].msgcount!r}, not a count")
        return reader

    def _note_damage(self, text: str, prefix: str | None = None) -> None:
        self.damage = text if prefix is None else f"{prefix}; {text}"
        log.warning("bag %s is damaged: %s", self.path, text)

    def close(self) -> None:
        reader, self._reader = self._reader, None
        if reader is not None:
            reader.close()

    def __enter__(self) -> BagReader:
        return self.open()

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> Literal[False]:
        self.close()
        return False

    # -- contents ------------------------------------------------------------------------------------
    @property
    def topics(self) -> dict[str, BagTopic]:
        """Topic name -> BagTopic, sorted by name."""
        reader = self._require_open()
        out = {}
        for name, info in sorted(reader.topics.items()):
            qos = info.connections[0].ext.offered_qos_profiles if info.connections else []
            out[name] = BagTopic(name, info.msgtype or "", info.msgcount, list(qos))
        return out

    @property
    def message_count(self) -> int:
        return sum(t.count for t in self.topics.values())

    def messages(self, topics: Iterable[str] | None = None, *, start_ns: int | None = None,
                 stop_ns: int | None = None, skip_undecodable: bool = False) -> Iterator[BagMessage]:
        """Deserialised messages in time order, of `topics` (default all), with start_ns <= stamp < stop_ns.

        A full pass (no start/stop) compares what the storage gave with the counts the bag recorded:
        messages missing (a garbled chunk, which rosbags skips silently) are counted in `losses`, and so
        are undecodable ones when `skip_undecodable` lets the pass go on past them. Where rosbags stops
        inside an MCAP file (a chunk that does not decompress), the stream reader goes on past that chunk.

        Raises:
            BagError: a requested topic is not in the bag, storage past the last good message is unreadable,
                or (unless `skip_undecodable`) a message cannot be decoded.
        """
        reader = self._require_open()
        available = reader.topics
        if topics is None:
            connections = [c for info in available.values() for c in info.connections]
        else:
            wanted = [topics] if isinstance(topics, str) else list(topics)
            if missing := [t for t in wanted if t not in available]:
                raise BagError(f"bag {self.path}: no topic {', '.join(missing)}; it has {', '.join(sorted(available))}")
            connections = [c for t in wanted for c in available[t].connections]
        if not connections:
            return
        expected = ({t: available[t].msgcount for t in {c.topic for c in connections}}
                    if start_ns is None and stop_ns is None else {})
        seen, undecodable = Counter(), Counter()
        stream = self._raw_stream(connections, start_ns, stop_ns)
        while True:
            try:
                connection, stamp, raw, deserialize = next(stream)
            except StopIteration:
                break
            except BagError:
                self._note_pass(expected, seen, undecodable)
                raise
            seen[connection.topic] += 1
            try:
                msg = deserialize(raw, connection.msgtype)
            except Exception as exc:
                error = BagError(f"bag {self.path}: topic {connection.topic} at {stamp} ns: cannot decode "
                                 f"{connection.msgtype}: {exc}")
                if not skip_undecodable:
                    raise error from exc
                undecodable[connection.topic] += 1
                self.losses.first_error.setdefault(connection.topic, f"first at {stamp} ns: {exc}")
                log.warning("%s (skipped)", error)
                continue
            yield BagMessage(connection.topic, connection.msgtype, stamp, msg)
        self._note_pass(expected, seen, undecodable)

    def _raw_stream(self, connections, start_ns: int | None = None, stop_ns: int | None = None):
        """(connection, log stamp, CDR bytes, deserialise) in time order. Where rosbags stops inside an MCAP
        file (a chunk that does not decompress), the stream reader goes on past that chunk.

        Raises:
            BagError: storage past the last good message is unreadable.
        """
        reader = self._require_open()
        stream = reader.messages(connections=connections, start=start_ns, stop=stop_ns)
        deserialize, last, at_last = reader.deserialize, -1, set()  # time order: what was given at `last`
        while True:
            try:
                connection, stamp, raw = next(stream)
            except StopIteration:
                return
            except Exception as exc:
                resumed = None if isinstance(reader, SalvageSource) or len(self._files) != 1 else \
                    resume_after(self._files[0], {c.topic for c in connections}, last, at_last, start_ns, stop_ns)
                if resumed is None:
                    raise BagError(f"bag {self.path}: cannot read past the last good message: {exc}") from exc
                reader, stream = resumed
                deserialize = reader.deserialize
                log.warning("bag %s: %s; reading on past the damaged chunk", self.path, exc)
                continue
            if stamp != last:
                last, at_last = stamp, set()
            at_last.add((connection.topic, stamp))
            yield connection, stamp, raw, deserialize

    def _note_pass(self, expected: dict[str, int], seen: Counter, undecodable: Counter) -> None:
        before = self.losses.total
        self.losses.note_pass(expected, seen, undecodable)
        if (missing := sum(self.losses.unreadable.values())) and self.losses.total > before and self.damage is None:
            self._note_damage(f"{missing} recorded messages on {len(self.losses.unreadable)} topics could not be "
                              f"read (a damaged chunk; `losses` names them)")

    def header_stamps(self, topics: Iterable[str]) -> Iterator[tuple[str, int]]:
        """(topic, header stamp ns) of every message of `topics` (types that begin with a std_msgs/Header),
        in time order, read from the CDR bytes without decoding the rest (a replay's timeline, cheaply).

        Raises:
            BagError: a topic is not in the bag, or a message cannot be read.
        """
        reader = self._require_open()
        available = reader.topics
        wanted = list(topics)
        if missing := [t for t in wanted if t not in available]:
            raise BagError(f"bag {self.path}: no topic {', '.join(missing)}; it has {', '.join(sorted(available))}")
        connections = [c for t in wanted for c in available[t].connections]
        if not connections:
            return
        for connection, stamp, raw, deserialize in self._raw_stream(connections):
            yield connection.topic, _header_stamp(raw, lambda: deserialize(raw, connection.msgtype),
                                                  f"bag {self.path}: topic {connection.topic} at {stamp} ns")

    def _require_open(self) -> AnyReader | SalvageSource:
        if self._reader is None:
            raise BagError(f"bag {self.path} is not open; use `with BagReader(...) as bag:`")
        return self._reader


def _header_stamp(raw: bytes, decode, where: str) -> int:
    """The header stamp of a CDR message whose first field is a std_msgs/Header; `decode()` otherwise."""
    if len(raw) >= 12 and raw[0] == 0 and raw[1] in (0, 1):  # CDR encapsulation: big / little endian
        order = "<" if raw[1] == 1 else ">"
        sec, nanosec = struct.unpack_from(order + "iI", raw, 4)
        return sec * 1_000_000_000 + nanosec
    try:
        header = decode().header
    except Exception as exc:
        raise BagError(f"{where}: cannot read its header stamp: {exc}") from exc
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)
