"""`python -m avatarpose_ros.tools.bench`: the end-to-end latency it reports is measured from the player's
publish to the separate subscriber, and its smallest configuration runs end to end (on its own DDS domain)."""
from __future__ import annotations

import json

import pytest

from avatarpose_ros.tools.bench import end_to_end_latencies
from ros_dds_ids import domain_id

MS = 1_000_000


def _frame(stamp: int, published_ms: float) -> list[dict]:
    """The player's log records of one frame: two cameras' streams, the last handed over at `published_ms`."""
    return [{"topic": f"/cam{c}/{s}", "stamp_ns": stamp, "published_ns": int((published_ms - 2 + c) * MS)}
            for c in (0, 1) for s in ("image_raw", "keypoints")]


def _outputs(stamp: int, received_ms: float) -> list[dict]:
    return [{"topic": "/avatarpose/people", "stamp_ns": stamp, "received_ns": int(received_ms * MS)},
            {"topic": "/avatarpose/markers", "stamp_ns": stamp, "received_ns": int((received_ms + 1) * MS)}]


def _diag(window: int, stamp: int, received_ms: float, latency_ms: float) -> dict:
    return {"topic": "/diagnostics", "stamp_ns": stamp, "received_ns": int(received_ms * MS),
            "status": [{"window": str(window), "new_frames": "2", "latency_ms": str(latency_ms),
                        "stage_init_ms": "5.0", "queued_ms": "0.0"}]}


def test_latency_runs_from_the_last_input_published_to_the_last_output_received():
    stamps = [100, 200, 300, 400, 500, 600]  # three 2-frame windows; the third is dropped by the refiner
    sent = [{"topic": "/tf_static", "stamp_ns": 0, "published_ns": 0}]
    for k, stamp in enumerate(stamps):
        sent += _frame(stamp, 1000 + 33 * k)
    received = (_outputs(100, 1050) + _outputs(200, 1075) + [_diag(0, 200, 1080, 30.0)]
                + _outputs(300, 1200) + _outputs(400, 1160) + [_diag(1, 400, 1205, 90.0)])
    result = end_to_end_latencies(sent, received, window=2)
    # window 0: last input of frame 200 at 1033 - 2 + 1 = 1032 ms; its last output (markers of 200) at 1076
    # window 1: last input of frame 400 at 1099 - 2 + 1 = 1098 ms; its last output (markers of 300) at 1201
    assert [round(w["end_to_end_ms"], 3) for w in result["windows"]] == [44.0, 103.0]
    assert result["latency_ms"]["n"] == 2 and result["latency_ms"]["p50"] == pytest.approx(73.5)
    assert result["latency_ms"]["max"] == 103.0 and 44.0 < result["latency_ms"]["p99"] <= 103.0
    assert result["refiner_latency_ms"]["p50"] == pytest.approx(60.0)
    assert result["windows_in"] == 3 and result["windows_published"] == 2 and result["windows_incomplete"] == 0


def test_a_window_missing_an_output_is_not_timed():
    sent = _frame(100, 1000) + _frame(200, 1033)
    received = _outputs(100, 1050) + [_outputs(200, 1070)[0], _diag(0, 200, 1080, 30.0)]  # no markers of 200
    result = end_to_end_latencies(sent, received, window=2)
    assert result["windows_incomplete"] == 1 and result["latency_ms"]["n"] == 0


def test_smallest_configuration_runs_end_to_end(sample_bag, loopback_env, monkeypatch, capsys):
    pytest.importorskip("cyclonedds")
    from avatarpose_ros.tools import bench

    for key, value in loopback_env.items():
        monkeypatch.setenv(key, value)
    assert bench.main(["--bag", str(sample_bag), "--live-presets", "joints", "--loops", "1", "--idle-exit", "2",
                       "--domain", str(domain_id(3))]) == 0
    result = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    replay = result["replay_init"]
    assert replay["frames"] == 16 and replay["mpjpe_mm"] < 80 and result["baseline"]["initialiser_s"] > 0
    live = result["live_dds"]["joints"]
    assert live["windows_in"] == 4 and live["windows_published"] + live["dropped_windows"] == 4
    assert live["windows_incomplete"] == 0 and live["latency_ms"]["n"] == live["windows_published"] >= 1
    assert 0 < live["latency_ms"]["p50"] <= live["latency_ms"]["p99"] <= live["latency_ms"]["max"]


def test_pacing_bench_smallest_configuration_runs_end_to_end(sample_bag, loopback_env, monkeypatch, capsys):
    """`tools.bench_pacing`: one run, one spread, one subscriber; it counts what a depth-10 subscriber got."""
    pytest.importorskip("cyclonedds")
    from avatarpose_ros.tools import bench_pacing

    for key, value in loopback_env.items():
        monkeypatch.setenv(key, value)
    assert bench_pacing.main(["--bag", str(sample_bag), "--spreads", "1", "--callbacks-ms", "1", "--runs", "1",
                              "--window", "4", "--loops", "1", "--domain", str(domain_id(8))]) == 0
    result = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    (run,) = result["runs"]["spread_1"]
    assert result["frames"] == 16 and run["1ms"]["of"] == 16 and run["1ms"]["received"] == 16
    assert run["1ms"]["window_span_ms"] >= 0
