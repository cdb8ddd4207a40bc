"""What ROS-default subscribers receive of the refiner's outputs, by output pacing: a benchmark on loopback DDS.

    python -m avatarpose_ros.tools.bench_pacing [--spreads 0,1,20] [--callbacks-ms 1,10] [--runs 2]
                                                [--window 20] [--loops 4] [--domain N]

Per run and `output_spread`: the refiner (`refiner --dds --preset joints --window W --stride W`, no
overlay), the player (`tools.play_bag --reliable --loop L`: the 16-frame sample bag L times at 30
frames/s) and, in this process, one subscriber per callback cost: reliable, KEEP_LAST 10 (ROS's default),
its own participant and thread, sleeping that long per message. Reported per spread and callback: the
people messages received of those published, per run, and the added time the pacing costs (the span from
a window's first to last people message at the subscriber, median over windows). JSON on the last line.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
CAMERAS = "cam0,cam1,cam2,cam3"


class _Subscriber:
    """A depth-10 reliable reader of /avatarpose/people on its own participant and thread."""

    def __init__(self, domain: int, callback_s: float):
        from ..transports.dds_node import DdsNode

        self.callback_s = callback_s
        self.received: list[tuple[int, float]] = []  # (header stamp, receive time)
        self.node = DdsNode(domain, name=f"bench_subscriber_{int(callback_s * 1e3)}ms")
        self.node.subscribe("/avatarpose/people", "avatarpose_msgs/msg/SMPLPersonArray", self._on, qos="reliable",
                            depth=10)
        self.node.spin()

    def _on(self, _topic: str, msg) -> None:
        self.received.append((msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec, time.monotonic()))
        time.sleep(self.callback_s)


def _run(spread: float, callbacks: list[float], args, domain: int, work: Path) -> dict:
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    config = work / f"spread_{spread}.yaml"
    config.write_text(f"output_spread: {spread}\noverlay_camera: ''\n")
    subscribers = [_Subscriber(domain, c) for c in callbacks]
    common = ["--domain", str(domain), "--loopback"]
    refiner = subprocess.Popen([sys.executable, "-m", "avatarpose_ros.cli", "--dds", *common, "--cameras", CAMERAS,
                                "--preset", "joints", "--window", str(args.window), "--stride", str(args.window),
                                "--sensor-qos", "reliable", "--idle-exit", "2", "--duration", "300",
                                "--config", str(config)], env=env, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 120
        while any(s.node.matched_publishers("/avatarpose/people") < 1 for s in subscribers):
            if time.monotonic() > deadline or refiner.poll() is not None:
                raise SystemExit("the refiner never matched the subscribers")
            time.sleep(0.05)
        subprocess.run([sys.executable, "-m", "avatarpose_ros.tools.play_bag", str(args.bag), *common, "--wait-for",
                        "1", "--wait", "60", "--reliable", "--loop", str(args.loops)], env=env, check=True,
                       capture_output=True, timeout=300)
        refiner.wait(timeout=120)
        time.sleep(1.0)
    finally:
        if refiner.poll() is None:
            refiner.kill()
        for s in subscribers:
            s.node.close()
    frames = 16 * args.loops
    out = {}
    for s in subscribers:
        times = [t for _, t in sorted(s.received)]
        spans = [times[i + args.window - 1] - times[i] for i in range(0, len(times) - args.window + 1, args.window)]
        out[f"{int(s.callback_s * 1e3)}ms"] = {"received": len({st for st, _ in s.received}), "of": frames,
                                                "window_span_ms": round(1e3 * sorted(spans)[len(spans) // 2], 1)
                                                if spans and len(times) == frames else None}
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="bench_pacing", description=__doc__.split("\n\n")[0])
    p.add_argument("--bag", type=Path, default=REPO / "bags" / "handshake_18_01_19_01")
    p.add_argument("--spreads", default="0,1,20", help="output_spread values, comma-separated")
    p.add_argument("--callbacks-ms", default="1,10", help="subscriber callback costs, comma-separated")
    p.add_argument("--runs", type=int, default=2)
    p.add_argument("--window", type=int, default=20)
    p.add_argument("--loops", type=int, default=4)
    p.add_argument("--domain", type=int, default=None, help="first DDS domain id (one per run)")
    args = p.parse_args(argv)
    from ..transports.dds_wire import LOOPBACK_XML

    spreads = [float(x) for x in args.spreads.split(",")]
    callbacks = [float(x) / 1e3 for x in args.callbacks_ms.split(",")]
    domain = args.domain if args.domain is not None else 100 + os.getpid() % 100
    results: dict[str, list] = {}
    with tempfile.TemporaryDirectory() as tmp:
        xml = Path(tmp) / "cyclonedds.xml"
        xml.write_text(LOOPBACK_XML)
        os.environ["CYCLONEDDS_URI"] = xml.as_uri()  # this process's subscribers and the children: loopback
        for run in range(args.runs):
            for spread in spreads:
                res = _run(spread, callbacks, args, domain, Path(tmp))
                domain = 20 + (domain - 19) % 200
                print(f"run {run} output_spread {spread:g}: {res}", flush=True)
                results.setdefault(f"spread_{spread:g}", []).append(res)
    load = os.getloadavg()
    print(json.dumps({"window": args.window, "frames": 16 * args.loops, "load": [round(x, 1) for x in load],
                      "runs": results}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
