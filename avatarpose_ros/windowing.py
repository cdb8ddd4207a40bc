"""Windows of synchronised frames: buffer W, process, publish the frames not yet published, slide by a stride.

With stride < window consecutive windows overlap: every frame is processed in several windows (context
for the temporal stages) but published once, from the first window that holds it as new. At the end of
a stream the remaining frames go out as a last window of up to W frames. Offline mode is one window of
the whole sequence.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any


@dataclass
class Window:
    """Frames to process (each a (index, stamp_ns, members) triple) and where the unpublished ones start."""

    number: int
    frames: list[tuple[int, int, dict[str, Any]]]
    publish_from: int = 0
    final: bool = False
    completed_at: float = 0.0  # perf_counter() when the window was handed to the worker

    @property
    def new_frames(self) -> int:
        return len(self.frames) - self.publish_from


@dataclass
class Windower:
    """Collects frames into windows of `size` sliding by `stride`; `offline` waits for `flush`."""

    size: int
    stride: int
    offline: bool = False
    _buffer: list = field(default_factory=list)
    _published: int = 0  # frames of the buffer already published
    _count: int = 0

    def add(self, frame: tuple[int, int, dict[str, Any]]) -> Window | None:
        """Append a frame; return the window it completes, if any."""
        self._buffer.append(frame)
        if self.offline or len(self._buffer) < self.size:
            return None
        window = self._emit(final=False)
        self._buffer = self._buffer[self.stride:]
        self._published = len(self._buffer)
        return window

    def flush(self) -> Window | None:
        """The last window (frames not yet published, with up to `size` frames of context; all in offline)."""
        if self._published >= len(self._buffer):
            return None
        if not self.offline and len(self._buffer) > self.size:
            drop = len(self._buffer) - self.size
            self._buffer, self._published = self._buffer[drop:], max(0, self._published - drop)
        window = self._emit(final=True)
        self._buffer, self._published = [], 0
        return window

    def _emit(self, final: bool) -> Window:
        self._count += 1
        return Window(self._count - 1, list(self._buffer), self._published, final)
