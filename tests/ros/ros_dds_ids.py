"""DDS domain ids for the tests: one per test and process, so parallel runs do not hear each other.

Offsets in use: 1 test_dds_live (three processes), 2 test_dds_live (CDR in-process), 3 test_ros_bench
(tools.bench), 4-5 test_dds_graph (in-process, Humble/Jazzy), 6 test_dds_graph (refiner process),
7 test_dds_pacing, 8 test_ros_bench (tools.bench_pacing), 9 test_dds_flush.
"""
from __future__ import annotations

import os


def domain_id(offset: int) -> int:
    """A DDS domain id of this test process (0..232 are valid), distinct per test by `offset`."""
    return 20 + (os.getpid() * 7 + offset) % 200
