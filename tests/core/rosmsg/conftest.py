"""Fixtures of the rosmsg tests."""

import pytest

from avatarpose_core.rosmsg import get_typestore


@pytest.fixture(scope="session")
def store():
    return get_typestore("humble")
