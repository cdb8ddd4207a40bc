"""Work off the callback thread: a worker thread fed through a bounded queue that never blocks a callback.

When the queue is full the oldest waiting item is dropped, counted and warned about: a live refiner
falls behind by skipping windows, not by stalling its subscriptions. Offline transports (a bag) may
ask `submit(block=True)` instead, trading latency for completeness.
"""
from __future__ import annotations

import logging
import threading
from collections import deque
from collections.abc import Callable
from typing import Any

log = logging.getLogger(__name__)


class Worker:
    """Run `handle(item)` for submitted items on one background thread (or inline when `threaded` is False)."""

    def __init__(self, handle: Callable[[Any], None], maxsize: int, *, threaded: bool = True, name: str = "refiner"):
        self.handle = handle
        self.maxsize = maxsize
        self.threaded = threaded
        self.dropped = 0
        self.error: BaseException | None = None
        self._queue: deque = deque()
        self._cond = threading.Condition()
        self._busy = False
        self._closed = False
        self._thread = None
        if threaded:
            self._thread = threading.Thread(target=self._loop, name=f"{name}-worker", daemon=True)
            self._thread.start()

    def submit(self, item: Any, *, block: bool = False) -> None:
        """Queue `item`; when full, drop the oldest queued item (block=False) or wait for room (block=True)."""
        if not self.threaded:
            self.handle(item)
            return
        with self._cond:
            if self.error is not None:
                raise self.error
            if block:
                self._cond.wait_for(lambda: len(self._queue) < self.maxsize or self.error is not None)
            elif len(self._queue) >= self.maxsize:
                self._queue.popleft()
                self.dropped += 1
                log.warning("refiner falling behind: dropped the oldest queued window (%d dropped so far)",
                            self.dropped)
            self._queue.append(item)
            self._cond.notify_all()

    def join(self, timeout: float | None = None) -> bool:
        """Wait until everything submitted is handled; re-raise a failure of the worker."""
        if self.threaded:
            with self._cond:
                done = self._cond.wait_for(lambda: (not self._queue and not self._busy) or self.error is not None,
                                           timeout)
            if self.error is not None:
                raise self.error
            return done
        return True

    def close(self) -> None:
        with self._cond:
            self._closed = True
            self._cond.notify_all()
        if self._thread is not None:
            self._thread.join(timeout=10)

    def _loop(self) -> None:
        while True:
            with self._cond:
                self._cond.wait_for(lambda: self._queue or self._closed)
                if not self._queue:
                    return
                item = self._queue.popleft()
                self._busy = True
                self._cond.notify_all()
            try:
                self.handle(item)
            except BaseException as exc:  # surfaced to the caller on the next submit/join
                log.error("refiner worker failed: %s", exc)
                with self._cond:
                    self.error = exc
                    self._busy = False
                    self._cond.notify_all()
                return
            with self._cond:
                self._busy = False
                self._cond.notify_all()
