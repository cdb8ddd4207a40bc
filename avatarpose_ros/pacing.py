"""Paced publication: a window's outputs spread over time, so that subscribers with ROS's default depth 10
receive all of them.

A window's frames are computed together and would go out as one burst; a reliable KEEP_LAST 10
subscriber that does not take them as fast as they arrive keeps only the last ten. The pacer spaces the
frames of a window evenly over `spread` input frame periods: frame k of n goes out k * spread * dt / n
after the first (dt: the median spacing of the window's stamps). With spread 1 the last frame goes out at
most one frame period later than in a burst; with spread = stride the outputs follow the input frame rate.
"""
from __future__ import annotations

import time
from collections.abc import Callable

MAX_FRAME_PERIOD_S = 1.0  # a gap in the stamps is not a frame period: never wait longer than this per frame


class FramePacer:
    """Hold each frame's outputs until its turn within the window (`begin` a window, `wait` before each frame)."""

    def __init__(self, spread: float, *, clock: Callable[[], float] = time.monotonic,
                 sleep: Callable[[float], None] = time.sleep):
        if spread < 0:
            raise ValueError(f"spread must be >= 0 frame periods, got {spread}")
        self.spread = spread
        self._clock, self._sleep = clock, sleep
        self._gap_s = 0.0
        self._start: float | None = None
        self._next = 0

    def begin(self, stamps_ns: list[int]) -> None:
        """The next frames to go out are these (stamps in nanoseconds, ascending)."""
        distinct = sorted(set(stamps_ns))
        steps = sorted(b - a for a, b in zip(distinct, distinct[1:]))
        period_s = min(steps[len(steps) // 2] / 1e9, MAX_FRAME_PERIOD_S) if steps else 0.0
        self._gap_s = self.spread * period_s / max(len(stamps_ns), 1)
        self._start, self._next = None, 0

    def wait(self) -> None:
        """Return when the next frame's turn has come (at once for the first frame of a window)."""
        now = self._clock()
        if self._start is None:
            self._start = now
        delay = self._start + self._next * self._gap_s - now
        if delay > 0:
            self._sleep(delay)
        self._next += 1
