"""Timelines: which synchronised topics hold a message at each instant, so that a frame need not wait
for a camera that is known to be missing at its stamp.

A bag's stamps are all known up front (`BagReader.header_stamps` reads them without decoding payloads):
`Timeline` holds them and `TimelineSynchronizer` sends each instant's set out as soon as the messages the
bag holds for it are in. Live, only the past is known: each input's messages come in stamp order, so once
every input has sent a later stamp an instant is final (`decided_sets`). Instants are grouped as the
ApproximateTimeSynchronizer matches (stamps of one set span less than `slop`, one message per topic),
and stamped as it stamps a set: with the newest member's stamp.
"""
from __future__ import annotations

import logging
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np

from .sync import SyncStats

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Instant:
    """One frame of the timeline: `members` topic -> the stamp of its message; `stamp_ns` the newest."""

    stamp_ns: int
    members: dict[str, int]


def group_instants(stamps: Iterable[tuple[str, int]], slop_s: float) -> list[Instant]:
    """Group (topic, stamp) pairs into instants, in stamp order: one message per topic, stamps spanning
    less than `slop_s` (strict, as the synchroniser)."""
    slop = int(round(slop_s * 1e9))
    instants: list[Instant] = []
    current: dict[str, int] = {}
    start = 0
    for stamp, topic in sorted({(s, t) for t, s in stamps}):
        if current and (stamp - start >= slop or topic in current):
            instants.append(Instant(max(current.values()), current))
            current = {}
        if not current:
            start = stamp
        current[topic] = stamp
    if current:
        instants.append(Instant(max(current.values()), current))
    return instants


@dataclass
class Timeline:
    """A bag's instants in compact form (a long bag holds millions of messages): per topic its sorted
    stamps and the instant each belongs to; per instant its stamp and how many messages it holds."""

    stamps: dict[str, np.ndarray]       # topic -> (M,) int64 sorted header stamps
    instant_of: dict[str, np.ndarray]   # topic -> (M,) instant index of each
    instant_stamp: np.ndarray           # (N,) the newest stamp of each instant
    instant_size: np.ndarray            # (N,) messages in each instant

    @classmethod
    def from_stamps(cls, pairs: Iterable[tuple[str, int]], slop_s: float) -> Timeline:
        """Group (topic, stamp) pairs as `group_instants` does."""
        per_topic: dict[str, list[int]] = {}
        for topic, stamp in pairs:
            per_topic.setdefault(topic, []).append(stamp)
        topics = sorted(per_topic)
        arrays = [np.unique(np.asarray(per_topic[t], dtype=np.int64)) for t in topics]
        if not arrays:
            return cls({}, {}, np.zeros(0, np.int64), np.zeros(0, np.int64))
        stamps = np.concatenate(arrays)
        ids = np.concatenate([np.full(len(a), i) for i, a in enumerate(arrays)])
        order = np.lexsort((ids, stamps))
        slop = int(round(slop_s * 1e9))
        instant = np.empty(len(stamps), np.int64)
        k, start, members = -1, 0, set()
        for j, stamp, topic in zip(order.tolist(), stamps[order].tolist(), ids[order].tolist()):
            if k < 0 or stamp - start >= slop or topic in members:
                k, start, members = k + 1, stamp, set()
            members.add(topic)
            instant[j] = k
        newest = np.zeros(k + 1, np.int64)
        np.maximum.at(newest, instant, stamps)
        bounds = np.cumsum([0] + [len(a) for a in arrays])
        return cls({t: a for t, a in zip(topics, arrays)},
                   {t: instant[bounds[i]:bounds[i + 1]] for i, t in enumerate(topics)},
                   newest, np.bincount(instant, minlength=k + 1))

    def __len__(self) -> int:
        return len(self.instant_stamp)

    def instant(self, topic: str, stamp_ns: int) -> int | None:
        """The instant of `topic`'s message stamped `stamp_ns`, None if the timeline has no such message."""
        stamps = self.stamps.get(topic)
        if stamps is None:
            return None
        i = int(np.searchsorted(stamps, stamp_ns))
        return int(self.instant_of[topic][i]) if i < len(stamps) and stamps[i] == stamp_ns else None

    def members(self, k: int) -> list[str]:
        """The topics with a message in instant `k`."""
        out = []
        for topic, of in self.instant_of.items():
            i = int(np.searchsorted(of, k))
            if i < len(of) and of[i] == k:
                out.append(topic)
        return out


class TimelineSynchronizer:
    """Sets per instant of a known timeline: a set goes out once every message the timeline holds for
    its instant has arrived (same `add` interface as ApproximateTimeSynchronizer).

    Args:
        timeline: the bag's instants.
        max_pending: instants kept waiting for a message; beyond, the oldest goes out with what it has
            (a message the timeline promised but the bag did not deliver, e.g. past damage).
    """

    def __init__(self, timeline: Timeline, max_pending: int = 64):
        self.timeline = timeline
        self.max_pending = max_pending
        self.inputs = sorted(timeline.stamps)
        self.stats = SyncStats(evicted_per_input={name: 0 for name in self.inputs})
        self.incomplete = 0   # sets sent out without a member the timeline promised
        self.unexpected = 0   # messages whose (topic, stamp) is not on the timeline
        self._pending: dict[int, dict[str, Any]] = {}

    def add(self, input_name: str, stamp_ns: int | None, msg: Any) -> list[tuple[int, dict[str, Any]]]:
        k = None if stamp_ns is None else self.timeline.instant(input_name, stamp_ns)
        if k is None:
            self.unexpected += 1
            log.warning("a message on %s stamped %s ns is not on the bag's timeline; ignored", input_name, stamp_ns)
            return []
        self.stats.received += 1
        members = self._pending.setdefault(k, {})
        members[input_name] = msg
        out = []
        if len(members) == self.timeline.instant_size[k]:
            del self._pending[k]
            out.append(self._emit(k, members))
        while len(self._pending) > self.max_pending:
            oldest = min(self._pending)
            out.append(self._emit(oldest, self._pending.pop(oldest), incomplete=True))
        return out

    def flush(self) -> list[tuple[int, dict[str, Any]]]:
        """Every instant still waiting, in stamp order, with the messages it has (the end of the bag)."""
        out = [self._emit(k, self._pending[k], incomplete=True) for k in sorted(self._pending)]
        self._pending.clear()
        return out

    def _emit(self, k: int, members: dict[str, Any], incomplete: bool = False) -> tuple[int, dict[str, Any]]:
        stamp = int(self.timeline.instant_stamp[k])
        if incomplete:
            self.incomplete += 1
            missing = sorted(set(self.timeline.members(k)) - set(members))
            log.warning("frame stamped %d ns goes out without %s (on the bag's timeline, never delivered)",
                        stamp, ", ".join(missing))
        self.stats.matched_sets += 1
        return stamp, members

    def pending(self) -> dict[str, int]:
        counts = {name: 0 for name in self.inputs}
        for members in self._pending.values():
            for name in members:
                counts[name] += 1
        return counts


def decided_sets(recent: dict[str, Iterable[tuple[int, Any]]], camera_topics: dict[str, list[str]],
                 after_ns: int, watermark_ns: int, slop_s: float) -> list[tuple[int, dict[str, Any]]]:
    """Live, the timeline known so far: the sets no later message can change. Each input's messages come
    in stamp order, so when every input has sent a stamp of at least `watermark_ns`, an instant that
    starts at least `slop` before it holds all it will ever hold; a camera or image missing there is
    known to be missing, not late.

    Args:
        recent: topic -> (stamp, msg) messages; those stamped after `after_ns` are not in a frame yet.
        camera_topics: active camera -> its synchronised topics.
    Returns:
        (stamp, {topic: msg}) of every instant decided but incomplete, in stamp order (a complete one has
        gone out through the synchroniser already).
    """
    slop = int(round(slop_s * 1e9))
    topics = [t for ts in camera_topics.values() for t in ts]
    messages = {(t, s): m for t in topics for s, m in recent.get(t, ()) if after_ns < s <= watermark_ns}
    if not messages:
        return []
    out = []
    for instant in group_instants(list(messages), slop_s):
        if min(instant.members.values()) + slop > watermark_ns:
            break
        if len(instant.members) < len(topics):
            out.append((instant.stamp_ns, {t: messages[(t, s)] for t, s in instant.members.items()}))
    return out
