"""Print what the refiner publishes over DDS: one line per message (JSON with --json).

    python -m avatarpose_ros.tools.listen [--domain N] [--count N] [--timeout S] [--json] [--loopback]
"""
from __future__ import annotations

import argparse
import json
import sys
import threading
import time

from avatarpose_core.rosmsg import stamp_ns

from ..config import RefinerConfig
from ..topics import output_topics


def describe(topic: str, msg) -> dict:
    """A short JSON-able description of an output message."""
    out = {"topic": topic, "received_ns": time.time_ns()}
    if hasattr(msg, "header"):
        out["stamp_ns"] = stamp_ns(msg.header)
    if hasattr(msg, "people"):
        out["people"] = [{"track_id": int(p.track_id), "joints": [[pt.x, pt.y, pt.z] for pt in p.joints]}
                         for p in msg.people]
    elif hasattr(msg, "markers"):
        out["stamp_ns"] = stamp_ns(msg.markers[0].header) if msg.markers else None
        out["markers"] = len(msg.markers)
        out["namespaces"] = sorted({m.ns for m in msg.markers if m.ns})
    elif hasattr(msg, "status"):
        out["status"] = [{"level": int(s.level), "message": s.message, **{kv.key: kv.value for kv in s.values}}
                         for s in msg.status]
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="refiner listen", description="print the refiner's outputs received over DDS")
    p.add_argument("--domain", type=int, default=0)
    p.add_argument("--count", type=int, default=0, help="exit after this many people messages (0: never)")
    p.add_argument("--timeout", type=float, default=0.0, help="exit after this many seconds (0: never)")
    p.add_argument("--json", action="store_true", help="one JSON object per line")
    p.add_argument("--depth", type=int, default=None, help="reader history depth (default: the topic's profile)")
    p.add_argument("--loopback", action="store_true", help="DDS on 127.0.0.1 only")
    p.add_argument("--wait-for", type=int, default=0,
                   help="print a {\"ready\": true} line once this many refiners publish people (then listen)")
    args = p.parse_args(argv)
    from ..transports.dds_node import DdsNode
    node = DdsNode(args.domain, loopback=args.loopback, name="avatarpose_listen")
    people_topic = output_topics(RefinerConfig()).get("people").topic
    seen = [0]
    done = threading.Event()
    lock = threading.Lock()

    def on_message(topic: str, msg) -> None:
        info = describe(topic, msg)
        with lock:
            if args.json:
                print(json.dumps(info), flush=True)
            else:
                brief = {k: v for k, v in info.items() if k not in ("people",)}
                if "people" in info:
                    brief["track_ids"] = [q["track_id"] for q in info["people"]]
                print(brief, flush=True)
            if topic == people_topic:
                seen[0] += 1
                if args.count and seen[0] >= args.count:
                    done.set()

    for out in output_topics(RefinerConfig(overlay_camera="")).values():
        node.subscribe(out.topic, out.msgtype, on_message, qos=out.qos, depth=args.depth)
    node.spin()
    start = time.monotonic()
    if args.wait_for:
        while node.matched_publishers(people_topic) < args.wait_for and time.monotonic() - start < (args.timeout or 1e9):
            time.sleep(0.02)
        print(json.dumps({"ready": node.matched_publishers(people_topic) >= args.wait_for}), flush=True)
    try:
        while not done.is_set() and (not args.timeout or time.monotonic() - start < args.timeout):
            done.wait(0.05)
    except KeyboardInterrupt:
        pass
    finally:
        node.close()
    return 0 if (not args.count or seen[0] >= args.count) else 1


if __name__ == "__main__":
    sys.exit(main())
