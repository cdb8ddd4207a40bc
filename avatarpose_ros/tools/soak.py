"""Soak the live refiner: 4 cameras at 30 fps over DDS on loopback for minutes, then a report (JSON last).

    python -m avatarpose_ros.tools.soak --minutes 10 [--domain N] [--fps 30] [--window 16] [--bag BAG]

A refiner process (`refiner --dds --loopback`, init stage, `joints` preset, reliable inputs) is started
and fed the sample bag's frames (keypoints, images, masks, camera_info; /tf_static once) re-stamped in a
loop at `--fps`: the same CDR bytes with a new header stamp, so the publisher costs little. This process
also subscribes to the refiner's people and /diagnostics. The report: frames in (published) and out
(people arrays received), windows dropped (from /diagnostics), frames lost without such a count, latency
from a frame's last message published to its people received (p50/p99/max) and the refiner's own
per-window latency, and the refiner's resident memory (VmRSS, sampled every 5 s) when its first output is
out, after a warm-up (the start) and at the end of the run. The checks (`ok`): memory growth under 50 MB, no frame lost uncounted, p99 reported.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np

from .mutations import TF, set_stamp

REPO = Path(__file__).resolve().parents[2]
SAMPLE_BAG = REPO / "bags" / "handshake_18_01_19_01"
PEOPLE, DIAGNOSTICS = "/avatarpose/people", "/diagnostics"


def rss_mb(pid: int) -> float | None:
    """Resident memory of process `pid` in MB (Linux /proc), None once it is gone."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    except OSError:
        return None
    return None


def _percentiles(values: list[float]) -> dict:
    if not values:
        return {"p50": None, "p99": None, "max": None, "count": 0}
    a = np.asarray(values)
    return {"p50": round(float(np.percentile(a, 50)), 1), "p99": round(float(np.percentile(a, 99)), 1),
            "max": round(float(a.max()), 1), "count": int(a.size)}


class _Outputs:
    """What comes back from the refiner: receive time per people stamp, /diagnostics values."""

    def __init__(self) -> None:
        self.received: dict[int, int] = {}
        self.window_latency_ms: list[float] = []
        self.dropped_windows = 0
        self.bad_input = 0
        self.active_cameras = ""
        self._lock = threading.Lock()

    def on_people(self, topic: str, msg) -> None:
        now = time.time_ns()
        stamp = int(msg.header.stamp.sec) * 10**9 + int(msg.header.stamp.nanosec)
        with self._lock:
            self.received.setdefault(stamp, now)

    def on_diagnostics(self, topic: str, msg) -> None:
        for status in msg.status:
            values = {kv.key: kv.value for kv in status.values}
            with self._lock:
                if "latency_ms" in values:
                    self.window_latency_ms.append(float(values["latency_ms"]))
                self.dropped_windows = max(self.dropped_windows, int(values.get("dropped_windows", 0)))
                self.bad_input = max(self.bad_input, int(values.get("bad_input", 0)))
                self.active_cameras = values.get("active_cameras", self.active_cameras)


def soak(minutes: float, *, domain: int = 77, fps: float = 30.0, window: int = 16, bag: Path = SAMPLE_BAG,
         warmup: float | None = None, start_timeout: float = 90.0) -> dict:
    """Run the soak (see the module docstring) and return the report. Memory growth is taken from the first
    sample `warmup` seconds in (default a quarter of the run, at most 60 s: start-up, the first windows and
    the queues filling up are not growth) to the end of publishing."""
    warmup = min(60.0, minutes * 60 / 4) if warmup is None else warmup
    from ..transports.dds_node import DdsNode
    from .fuzz import load_clean

    capture = load_clean(bag)
    cameras = capture.cameras
    cmd = [sys.executable, "-m", "avatarpose_ros.cli", "--dds", "--loopback", "--domain", str(domain),
           "--cameras", ",".join(cameras), "--preset", "joints", "--window", str(window), "--stride", str(window),
           "--sensor-qos", "reliable", "--idle-exit", "5", "--duration", str(minutes * 60 + start_timeout + 60)]
    env = dict(os.environ, PYTHONUNBUFFERED="1", OMP_NUM_THREADS=os.environ.get("OMP_NUM_THREADS", "1"))
    env.pop("ROS_DOMAIN_ID", None)
    log_path = Path(os.environ.get("TMPDIR", "/tmp")) / f"avatarpose_soak_{os.getpid()}.log"
    with open(log_path, "w") as log_file:
        refiner = subprocess.Popen(cmd, env=env, stdout=log_file, stderr=subprocess.STDOUT)
    node = DdsNode(domain, loopback=True)
    outputs = _Outputs()
    published: dict[int, int] = {}  # stamp -> wall ns its last message went out
    rss: list[tuple[float, float]] = []
    try:
        topics = {w.topic: w.msgtype for frame in capture.frames for w in frame}
        for topic, msgtype in topics.items():
            node.publisher(topic, msgtype, "reliable")
        for w in capture.tf:
            node.publisher(w.topic, w.msgtype, "static")
        node.subscribe(PEOPLE, "avatarpose_msgs/msg/SMPLPersonArray", outputs.on_people, qos="reliable", depth=200)
        node.subscribe(DIAGNOSTICS, "diagnostic_msgs/msg/DiagnosticArray", outputs.on_diagnostics, qos="reliable",
                       depth=200)
        node.spin()
        deadline = time.monotonic() + start_timeout
        while time.monotonic() < deadline and refiner.poll() is None and not (
                min(node.matched_subscribers(t) for t in topics) >= 1 and node.matched_publishers(PEOPLE) >= 1):
            time.sleep(0.1)
        if refiner.poll() is not None or min(node.matched_subscribers(t) for t in topics) < 1:
            raise RuntimeError(f"the refiner did not come up on DDS domain {domain} within {start_timeout:.0f} s "
                               f"(log {log_path})")
        time.sleep(1.0)  # discovery is per direction: let the refiner's writers match our readers too
        for w in capture.tf:
            node.publish_raw(w.topic, w.raw)
        period_ns = int(round(1e9 / fps))
        base = capture.stamps[0]
        total = int(minutes * 60 * fps)
        start = time.monotonic()
        next_rss = start
        for i in range(total):
            delay = start + i / fps - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            stamp = base + i * period_ns
            for w in capture.frames[i % len(capture.frames)]:
                node.publish_raw(w.topic, set_stamp(w.raw, stamp) if w.msgtype != TF else w.raw)
            published[stamp] = time.time_ns()
            now = time.monotonic()
            if now >= next_rss and outputs.received:  # memory once outputs flow, then every 5 s
                value = rss_mb(refiner.pid)
                if value is not None:
                    rss.append((round(now - start, 1), value))
                next_rss = now + 5.0
        publish_s = time.monotonic() - start
        end_rss = rss_mb(refiner.pid)
        if end_rss is not None:
            rss.append((round(time.monotonic() - start, 1), end_rss))
        try:
            exit_code = refiner.wait(timeout=120)
        except subprocess.TimeoutExpired:
            refiner.terminate()
            exit_code = refiner.wait(timeout=30)
        time.sleep(1.0)  # the last outputs in flight
    finally:
        node.close()
        if refiner.poll() is None:
            refiner.kill()
            refiner.wait()
    frames_in, frames_out = len(published), len(set(outputs.received) & set(published))
    lost = frames_in - frames_out - outputs.dropped_windows * window
    latency = [(outputs.received[s] - published[s]) / 1e6 for s in published if s in outputs.received]
    e2e, per_window = _percentiles(latency), _percentiles(outputs.window_latency_ms)
    warm = [v for t, v in rss if t >= warmup]
    start_mb, end_mb = (warm[0], warm[-1]) if len(warm) >= 2 else (None, None)
    growth = None if start_mb is None else round(end_mb - start_mb, 1)
    report = {
        "minutes": minutes, "fps": fps, "cameras": len(cameras), "window": window, "preset": "joints",
        "frames_in": frames_in, "frames_out": frames_out, "windows_dropped": outputs.dropped_windows,
        "frames_lost_uncounted": lost, "bad_input": outputs.bad_input, "active_cameras_at_end": outputs.active_cameras, "published_fps": round(frames_in / publish_s, 2),
        "latency_ms": e2e, "window_latency_ms": per_window,
        "rss_mb": {"first_output": rss[0][1] if rss else None, "start": start_mb, "end": end_mb, "growth": growth,
                   "max": max(v for _, v in rss) if rss else None, "warmup_s": warmup, "samples": len(rss)},
        "refiner_exit": exit_code, "refiner_log": str(log_path),
    }
    report["ok"] = bool(growth is not None and growth < 50 and lost <= 0 and e2e["p99"] is not None
                        and exit_code == 0 and frames_out > 0)
    return report


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m avatarpose_ros.tools.soak", description=__doc__.split("\n\n")[0])
    p.add_argument("--minutes", type=float, default=10.0)
    p.add_argument("--domain", type=int, default=77, help="DDS domain id (a free one: each run its own)")
    p.add_argument("--fps", type=float, default=30.0)
    p.add_argument("--window", type=int, default=16, help="refiner window (= stride)")
    p.add_argument("--bag", type=Path, default=SAMPLE_BAG, help="the frames to loop (a capture bag)")
    p.add_argument("--warmup", type=float, default=None,
                   help="seconds before the start memory sample (default: a quarter of the run, at most 60)")
    args = p.parse_args(argv)
    report = soak(args.minutes, domain=args.domain, fps=args.fps, window=args.window, bag=args.bag,
                  warmup=args.warmup)
    print(json.dumps(report))
    return 0 if report["ok"] else 1


if __name__ == "__main__":
    sys.exit(main())
