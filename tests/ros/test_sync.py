"""The synchroniser follows message_filters' ApproximateTimeSynchronizer rules (see sync.py's docstring)."""
from __future__ import annotations

import pytest

from avatarpose_ros.sync import ApproximateTimeSynchronizer

MS = 1_000_000


def make(inputs=("a", "b"), queue_size=5, slop=0.010, **kw):
    return ApproximateTimeSynchronizer(list(inputs), queue_size, slop, **kw)


def test_messages_within_slop_are_matched_and_removed():
    sync = make()
    assert sync.add("a", 100 * MS, "a100") == []
    [(stamp, members)] = sync.add("b", 104 * MS, "b104")
    assert stamp == 104 * MS and members == {"a": "a100", "b": "b104"}
    assert sync.pending() == {"a": 0, "b": 0}


def test_spread_equal_to_slop_is_not_a_match_strict_inequality():
    sync = make(slop=0.010)
    sync.add("a", 100 * MS, "a")
    assert sync.add("b", 110 * MS, "b") == []  # |dt| == slop: a candidate, but max - min < slop fails
    assert sync.pending() == {"a": 1, "b": 1}


def test_nearest_candidate_wins_and_older_unmatched_stay_queued():
    sync = make(slop=0.010)
    sync.add("a", 100 * MS, "a100")
    sync.add("a", 108 * MS, "a108")
    [(_, members)] = sync.add("b", 107 * MS, "b107")
    assert members["a"] == "a108"
    assert sync.pending() == {"a": 1, "b": 0}  # a100 still waits for a partner


def test_repeated_stamp_overwrites():
    sync = make()
    sync.add("a", 100 * MS, "first")
    sync.add("a", 100 * MS, "second")
    [(_, members)] = sync.add("b", 100 * MS, "b")
    assert members["a"] == "second"


def test_queue_overflow_drops_smallest_stamp_and_counts_it():
    sync = make(queue_size=2)
    for t in (10, 20, 30):
        sync.add("a", t * MS, f"a{t}")
    assert sync.stats.evicted == 1 and sync.stats.evicted_per_input["a"] == 1
    assert sync.add("b", 10 * MS, "b10") == []  # a10 was dropped
    [(_, members)] = sync.add("b", 21 * MS, "b21")
    assert members["a"] == "a20"


def test_three_inputs_need_a_combination_whose_spread_is_below_slop():
    sync = make(inputs=("a", "b", "c"), slop=0.010)
    sync.add("a", 100 * MS, "a")
    sync.add("b", 109 * MS, "b")
    # c at 91 is within slop of a's... no: candidates are relative to the new message c=91:
    # a (9 ms) is, b (18 ms) is not -> no match.
    assert sync.add("c", 91 * MS, "c91") == []
    # c at 105: a (5 ms) and b (4 ms) are candidates, spread 109 - 100 = 9 ms < 10 ms -> match.
    [(_, members)] = sync.add("c", 105 * MS, "c105")
    assert members == {"a": "a", "b": "b", "c": "c105"}
    assert sync.pending() == {"a": 0, "b": 0, "c": 1}


def test_headerless_messages_dropped_unless_allowed():
    sync = make()
    assert sync.add("a", None, "x") == [] and sync.stats.headerless_dropped == 1
    clock = iter([500 * MS, 501 * MS])
    sync = make(allow_headerless=True, clock=lambda: next(clock))
    sync.add("a", None, "a")
    [(_, members)] = sync.add("b", None, "b")
    assert members == {"a": "a", "b": "b"}


def test_callback_receives_sets_in_arrival_order():
    got = []
    sync = make(callback=lambda stamp, members: got.append((stamp, members["a"], members["b"])))
    for k in range(4):
        sync.add("a", (100 + 33 * k) * MS, f"a{k}")
    for k in range(4):
        sync.add("b", (101 + 33 * k) * MS, f"b{k}")
    assert [(a, b) for _, a, b in got] == [(f"a{k}", f"b{k}") for k in range(4)]


def test_bad_configuration_is_refused_with_clear_errors():
    with pytest.raises(ValueError, match="duplicate"):
        make(inputs=("a", "a"))
    with pytest.raises(ValueError, match="queue_size"):
        make(queue_size=0)
    with pytest.raises(KeyError, match="unknown synchroniser input"):
        make().add("zzz", 1, "m")
