"""The transport-free pipeline's own rules: windows slide by the stride and publish each frame once, and
the worker never blocks a callback (a full queue drops the oldest window, counted)."""
from __future__ import annotations

import threading

from avatarpose_ros.windowing import Windower
from avatarpose_ros.worker import Worker


def frames(n):
    return [(i, 1000 * i, {}) for i in range(n)]


def test_overlapping_windows_publish_every_frame_exactly_once():
    w = Windower(size=4, stride=2)
    windows = [x for f in frames(9) if (x := w.add(f)) is not None] + [w.flush()]
    published = [f[0] for x in windows for f in x.frames[x.publish_from:]]
    assert published == list(range(9))
    assert [[f[0] for f in x.frames] for x in windows] == [[0, 1, 2, 3], [2, 3, 4, 5], [4, 5, 6, 7], [6, 7, 8]]
    assert windows[-1].final and w.flush() is None


def test_offline_is_one_window_of_everything():
    w = Windower(size=4, stride=4, offline=True)
    assert all(w.add(f) is None for f in frames(10))
    last = w.flush()
    assert len(last.frames) == 10 and last.publish_from == 0


def test_a_full_worker_queue_drops_the_oldest_and_never_blocks():
    release, handled = threading.Event(), []
    worker = Worker(lambda item: (release.wait(5), handled.append(item)), maxsize=2)
    try:
        worker.submit("busy")
        while not worker._busy:  # the worker holds "busy"; the queue is empty
            pass
        for item in ("a", "b", "c", "d"):
            worker.submit(item)  # returns at once even though the worker is stuck
        assert worker.dropped == 2
        release.set()
        worker.join(timeout=5)
        assert handled == ["busy", "c", "d"]
    finally:
        release.set()
        worker.close()


def test_a_failing_window_is_reported_to_the_caller():
    worker = Worker(lambda item: 1 / 0, maxsize=2)
    worker.submit("x")
    try:
        worker.join(timeout=5)
    except ZeroDivisionError:
        pass
    else:
        raise AssertionError("the worker's failure was swallowed")
    finally:
        worker.close()
