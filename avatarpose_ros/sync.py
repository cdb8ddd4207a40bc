"""ApproximateTimeSynchronizer semantics (message_filters, Python, Humble..Rolling) in pure Python.

Every transport (rclpy, plain DDS, bag replay) feeds the same object, so the frames the refiner sees do not
depend on how the messages arrived. The rules, as message_filters implements them:

- one queue per input, keyed by stamp; a repeated stamp overwrites the queued message;
- beyond ``queue_size`` the smallest stamp of that queue is dropped;
- on a new message, the candidates of every *other* input are those within ``slop`` of its stamp
  (``|dt| <= slop``), sorted by ``|dt|``; an input without candidates means no match now;
- combinations are tried in that order (the new message fixed in its own slot); the first whose
  ``max - min < slop`` (strict) is emitted and its members removed from their queues;
- older unmatched messages stay queued until pushed out by ``queue_size``;
- messages without a stamp are dropped unless ``allow_headerless``, in which case they get the clock's now.
"""
from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

LOG = logging.getLogger(__name__)


@dataclass
class SyncStats:
    """What the synchroniser did, for diagnostics."""

    received: int = 0
    matched_sets: int = 0
    evicted: int = 0  # pushed out of a full queue before being matched
    headerless_dropped: int = 0
    evicted_per_input: dict[str, int] = field(default_factory=dict)


def first_combination(candidates: Sequence[Sequence[int]], stamp: int, slop_ns: int) -> list[int] | None:
    """The first combination in `itertools.product(*candidates)` order whose stamps, with `stamp`, span
    less than `slop_ns` (strict, as message_filters: slop 0 never matches), or None.

    Depth first, entering a branch only while some completion of it still fits, so the answer is the
    product's first fit without trying the product: many candidates within the slop on many inputs (a
    burst of stamps) cost polynomial time, not an exponential number of combinations.
    """
    def completable(i: int, lo: int, hi: int) -> bool:
        # the final set's earliest stamp is `lo` or a remaining candidate's; try each as the window start
        starts = [lo] + [d for c in candidates[i:] for d in c if hi - slop_ns < d < lo]
        return any(all(any(start <= d < start + slop_ns for d in c) for c in candidates[i:]) for start in starts)

    chosen: list[int] = []
    lo = hi = stamp
    if not completable(0, lo, hi):
        return None
    for i, options in enumerate(candidates):
        for d in options:  # the first option that keeps the set completable leads to the product's first fit
            nlo, nhi = min(lo, d), max(hi, d)
            if nhi - nlo < slop_ns and completable(i + 1, nlo, nhi):
                chosen.append(d)
                lo, hi = nlo, nhi
                break
        else:  # unreachable: the branch was completable
            return None
    return chosen


class ApproximateTimeSynchronizer:
    """Match one message per input whose stamps lie within ``slop`` seconds of each other.

    Args:
        inputs: names of the inputs (e.g. ``["/cam0/image_raw", "/cam0/keypoints", ...]``), in the order of
            the emitted tuples.
        queue_size: messages kept per input.
        slop: seconds.
        callback: called with ``(stamp_ns, {input: msg})`` for every matched set, where ``stamp_ns`` is the
            stamp of the newest member (the one that completed the set). Without a callback, matched sets are
            returned by :meth:`add`.
        allow_headerless: accept messages without a stamp, stamped with ``clock()``.
        clock: nanoseconds now, for headerless messages.
    """

    def __init__(
        self,
        inputs: Sequence[str],
        queue_size: int,
        slop: float,
        callback: Callable[[int, dict[str, Any]], None] | None = None,
        *,
        allow_headerless: bool = False,
        clock: Callable[[], int] = time.time_ns,
    ) -> None:
        if len(inputs) == 0:
            raise ValueError("ApproximateTimeSynchronizer needs at least one input")
        if len(set(inputs)) != len(inputs):
            raise ValueError(f"duplicate input names: {list(inputs)}")
        if queue_size < 1:
            raise ValueError(f"queue_size must be >= 1, got {queue_size}")
        if slop < 0:
            raise ValueError(f"slop must be >= 0 seconds, got {slop}")
        self.inputs = list(inputs)
        self.queue_size = int(queue_size)
        self.slop_ns = int(round(slop * 1e9))
        self.callback = callback
        self.allow_headerless = allow_headerless
        self.clock = clock
        self.stats = SyncStats(evicted_per_input={name: 0 for name in self.inputs})
        self._index = {name: i for i, name in enumerate(self.inputs)}
        self._queues: list[dict[int, Any]] = [{} for _ in self.inputs]
        self._lock = threading.Lock()

    def add(self, input_name: str, stamp_ns: int | None, msg: Any) -> list[tuple[int, dict[str, Any]]]:
        """Queue ``msg`` on ``input_name``; return the sets matched now (empty when a callback is set)."""
        try:
            slot = self._index[input_name]
        except KeyError:
            raise KeyError(f"unknown synchroniser input {input_name!r}; inputs are {self.inputs}") from None
        if stamp_ns is None:
            if not self.allow_headerless:
                self.stats.headerless_dropped += 1
                LOG.warning("dropping a message without a stamp on %s (allow_headerless is off)", input_name)
                return []
            stamp_ns = self.clock()
        with self._lock:
            self.stats.received += 1
            matched = self._add_locked(slot, int(stamp_ns), msg)
        if matched is None:
            return []
        if self.callback is not None:
            self.callback(*matched)
            return []
        return [matched]

    def _add_locked(self, slot: int, stamp: int, msg: Any) -> tuple[int, dict[str, Any]] | None:
        queue = self._queues[slot]
        queue[stamp] = msg
        while len(queue) > self.queue_size:
            del queue[min(queue)]
            self.stats.evicted += 1
            self.stats.evicted_per_input[self.inputs[slot]] += 1
        candidates: list[list[int]] = []
        for other, other_queue in enumerate(self._queues):
            if other == slot:
                continue
            near = [s for s in other_queue if abs(s - stamp) <= self.slop_ns]
            if not near:
                return None
            candidates.append(sorted(near, key=lambda s: abs(s - stamp)))
        combo = first_combination(candidates, stamp, self.slop_ns)
        if combo is None:
            return None
        stamps = list(combo)
        stamps.insert(slot, stamp)
        members = {name: q.pop(s) for name, q, s in zip(self.inputs, self._queues, stamps)}
        self.stats.matched_sets += 1
        return stamp, members

    def pending(self) -> dict[str, int]:
        """Messages queued per input, waiting for partners."""
        with self._lock:
            return {name: len(q) for name, q in zip(self.inputs, self._queues)}
