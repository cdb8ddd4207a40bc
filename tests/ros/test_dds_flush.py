"""DdsNode.flush, what the refiner's shutdown waits on: bounded, False while a reliable reader has not
acknowledged (its process stopped), True once it has."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from ros_dds_ids import domain_id

pytest.importorskip("cyclonedds")


def test_flush_waits_for_a_reliable_reader_and_gives_up_at_its_bound(loopback_env):
    from avatarpose_core.rosmsg import get_typestore, make_header
    from avatarpose_ros.transports.dds_node import DdsNode

    domain = domain_id(9)
    listener = subprocess.Popen([sys.executable, "-m", "avatarpose_ros.tools.listen", "--domain", str(domain),
                                 "--loopback", "--json", "--timeout", "60"], env=loopback_env,
                                stdout=subprocess.PIPE, text=True)
    node = DdsNode(domain, loopback=True)
    try:
        node.publisher("/avatarpose/people", "avatarpose_msgs/msg/SMPLPersonArray", "reliable")
        deadline = time.monotonic() + 40
        while node.matched_subscribers("/avatarpose/people") < 1 and time.monotonic() < deadline:
            time.sleep(0.05)
        assert node.matched_subscribers("/avatarpose/people") == 1
        assert node.flush(5.0)  # nothing written yet: acknowledged at once
        store = get_typestore()
        msg = store.types["avatarpose_msgs/msg/SMPLPersonArray"](header=make_header(123, "world", store), people=[])
        os.kill(listener.pid, signal.SIGSTOP)  # the reader can acknowledge nothing now
        try:
            _wait_stopped(listener.pid)  # a signal is delivered when the process is next scheduled
            node.publish("/avatarpose/people", msg)
            t0 = time.monotonic()
            assert not node.flush(0.5)
            assert 0.4 < time.monotonic() - t0 < 3.0  # bounded
        finally:
            os.kill(listener.pid, signal.SIGCONT)
        assert node.flush(20.0)
        line = listener.stdout.readline()
        assert json.loads(line)["stamp_ns"] == 123
    finally:
        node.close()
        listener.kill()
        listener.wait(timeout=10)


def _wait_stopped(pid: int, timeout: float = 10.0) -> None:
    """Until the kernel reports `pid` stopped (state T in /proc/PID/stat)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        with open(f"/proc/{pid}/stat") as fh:
            if fh.read().rsplit(")", 1)[1].split()[0] in ("T", "t"):
                return
        time.sleep(0.01)
    raise AssertionError(f"process {pid} did not stop within {timeout} s")
