"""The synchroniser's combination search equals message_filters' product order exactly, without its
exponential cost on bursts of stamps within the slop (which would stall a transport's reader thread)."""
from __future__ import annotations

import itertools
import time

import pytest

pytest.importorskip("hypothesis")
from hypothesis import given, settings, strategies as st  # noqa: E402

from avatarpose_ros.sync import ApproximateTimeSynchronizer, first_combination  # noqa: E402


def _product_first(candidates, stamp, slop):
    for combo in itertools.product(*candidates):
        stamps = [stamp, *combo]
        if max(stamps) - min(stamps) < slop:
            return list(combo)
    return None


@settings(max_examples=300, derandomize=True, database=None, deadline=None)
@given(stamp=st.integers(0, 40), slop=st.integers(0, 25),
       candidates=st.lists(st.lists(st.integers(0, 60), min_size=1, max_size=4, unique=True), min_size=1, max_size=4))
def test_the_search_finds_the_products_first_fit(stamp, slop, candidates):
    ordered = [sorted(c, key=lambda s: abs(s - stamp)) for c in candidates]
    assert first_combination(ordered, stamp, slop) == _product_first(ordered, stamp, slop)


def test_a_burst_of_stamps_within_the_slop_on_many_inputs_does_not_stall():
    names = [f"/cam{i}/keypoints" for i in range(12)]
    sync = ApproximateTimeSynchronizer(names, 30, 0.01)
    base = 10**12
    sync.add(names[0], base - 9_900_000, "early")
    sync.add(names[1], base + 9_900_000, "late")   # with "early": never within the slop
    for name in names[2:11]:
        for k in range(20):
            sync.add(name, base + k * 100_000, k)
    t = time.perf_counter()
    assert sync.add(names[11], base, "last") == []  # 20**9 combinations, none fits
    assert time.perf_counter() - t < 1.0
