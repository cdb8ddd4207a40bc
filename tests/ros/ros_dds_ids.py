"""DDS domain ids for the tests: one per test and process, so parallel runs do not hear each other."""
from __future__ import annotations

import os


def domain_id(offset: int) -> int:
    """A DDS domain id of this test process (0..232 are valid), distinct per test by `offset`."""
    return 20 + (os.getpid() * 7 + offset) % 200
