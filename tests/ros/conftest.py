"""Shared fixtures of the ROS layer tests: the sample bag, one replay of it, loopback DDS settings."""
from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
SAMPLE_BAG = REPO / "bags" / "handshake_18_01_19_01"


@pytest.fixture(scope="session")
def sample_bag() -> Path:
    if not (SAMPLE_BAG / "metadata.yaml").is_file():
        pytest.skip(f"the sample bag {SAMPLE_BAG} is not there")
    return SAMPLE_BAG


@pytest.fixture(scope="session")
def replay(sample_bag, tmp_path_factory):
    """One end-to-end replay of the sample bag at the init stage (default preset), shared by the tests."""
    from avatarpose_ros.config import RefinerConfig
    from avatarpose_ros.transports.bag import run_bag

    out = tmp_path_factory.mktemp("replay") / "out"
    run = run_bag(sample_bag, out, RefinerConfig(window=16, stride=16), copy_inputs=False, progress=False)
    return run


@pytest.fixture
def loopback_env(tmp_path):
    """Environment of child processes: cyclonedds on 127.0.0.1 only, no multicast, large messages."""
    from avatarpose_ros.transports.dds_wire import LOOPBACK_XML

    config = tmp_path / "cyclonedds.xml"
    config.write_text(LOOPBACK_XML)
    env = dict(os.environ, CYCLONEDDS_URI=config.as_uri(), PYTHONUNBUFFERED="1")
    env.pop("ROS_DOMAIN_ID", None)
    return env
