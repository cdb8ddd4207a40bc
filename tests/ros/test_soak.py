"""One minute of the soak (tools/soak.py): 4 cameras at 30 fps over DDS on loopback into a live refiner
process (init stage, joints preset). Checks what the 10-minute run is held to: memory growth under 50 MB
after the warm-up, no frame lost without a counted dropped window, latency percentiles reported. About
95 s on the shared build machine (the brief asks for this one-minute version in CI)."""
from __future__ import annotations

import json
import subprocess
import sys

import pytest

from ros_dds_ids import domain_id

pytest.importorskip("cyclonedds")


def test_one_minute_soak_keeps_memory_flat_and_counts_every_lost_window(sample_bag, loopback_env):
    run = subprocess.run([sys.executable, "-m", "avatarpose_ros.tools.soak", "--minutes", "1",
                          "--domain", str(domain_id(5)), "--bag", str(sample_bag)],
                         env=loopback_env, capture_output=True, text=True, timeout=300)
    report = json.loads(run.stdout.strip().splitlines()[-1])
    assert run.returncode == 0 and report["ok"], report
    assert report["frames_in"] == 1800 and report["frames_out"] > 0
    assert report["frames_lost_uncounted"] == 0
    assert report["frames_out"] + report["windows_dropped"] * report["window"] == report["frames_in"]
    assert report["rss_mb"]["growth"] < 50
    assert report["latency_ms"]["p99"] >= report["latency_ms"]["p50"] > 0
    assert report["refiner_exit"] == 0
