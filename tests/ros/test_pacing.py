"""FramePacer: a window's frames spread evenly over `spread` frame periods, never more, on a fake clock."""
from __future__ import annotations

import pytest

from avatarpose_ros.pacing import FramePacer

PERIOD_NS = 33_333_333


class FakeClock:
    def __init__(self):
        self.now = 100.0
        self.sleeps: list[float] = []

    def __call__(self) -> float:
        return self.now

    def sleep(self, seconds: float) -> None:
        self.sleeps.append(seconds)
        self.now += seconds


def _publish_times(pacer: FramePacer, clock: FakeClock, n: int, work_s: float = 0.0) -> list[float]:
    pacer.begin([i * PERIOD_NS for i in range(n)])
    times = []
    for _ in range(n):
        pacer.wait()
        times.append(clock.now)
        clock.now += work_s  # converting and writing the frame's messages
    return times


@pytest.mark.parametrize("spread", [0.0, 1.0, 16.0])
def test_frames_go_out_evenly_over_spread_frame_periods(spread):
    clock = FakeClock()
    pacer = FramePacer(spread, clock=clock, sleep=clock.sleep)
    times = _publish_times(pacer, clock, 16)
    gap = spread * PERIOD_NS / 1e9 / 16
    assert times == pytest.approx([100.0 + k * gap for k in range(16)])
    assert times[-1] - times[0] <= spread * PERIOD_NS / 1e9  # spread 1: at most one frame period later


def test_slow_frames_are_not_delayed_further_and_each_window_starts_at_once():
    clock = FakeClock()
    pacer = FramePacer(1.0, clock=clock, sleep=clock.sleep)
    times = _publish_times(pacer, clock, 16, work_s=0.01)  # 10 ms per frame > the 2.1 ms gap: no waiting
    assert clock.sleeps == [] and times == pytest.approx([100.0 + 0.01 * k for k in range(16)])
    clock.now += 5.0  # the next window, later
    start = clock.now
    assert _publish_times(pacer, clock, 4)[0] == start


def test_a_gap_in_the_stamps_is_not_taken_for_the_frame_period():
    clock = FakeClock()
    pacer = FramePacer(1.0, clock=clock, sleep=clock.sleep)
    pacer.begin([0, 10**9 * 3600])  # two frames an hour apart
    pacer.wait(), pacer.wait()
    assert sum(clock.sleeps) <= 1.0 / 2


def test_negative_spread_is_refused():
    with pytest.raises(ValueError, match="spread"):
        FramePacer(-1.0)
