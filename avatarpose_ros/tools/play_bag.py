"""Publish a bag's topics over DDS as ROS 2 topics, at the recorded rate (like `ros2 bag play`).

    python -m avatarpose_ros.tools.play_bag BAG [--domain N] [--rate R] [--topics T ...] [--loopback]

Each topic is offered with the QoS recorded in the bag (latched /tf_static included). With `--wait-for N`
playback first waits (up to `--wait` seconds) until N subscribers matched every camera stream (keypoints,
images, masks, camera_info), so a refiner started just before misses nothing. `--loop N` plays the bag N
times back to back, each pass stamped one bag span (plus a frame period) later than the one before, so a
subscriber sees one longer capture; `--log FILE` writes, per message sent, its topic, header stamp and the
wall clock (`time.time_ns()`) just before it was handed to DDS, one JSON object a line (for end-to-end
latency: `avatarpose_ros.tools.bench`).
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import sys
import time
from pathlib import Path

from avatarpose_core.rosmsg import BagError, BagReader, make_header, stamp_ns
from avatarpose_core.rosmsg.qos import qos_name_of

from ..errors import RefinerError
from ..exits import signal_of, status_of_signal

log = logging.getLogger(__name__)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="refiner play", description=__doc__.split("\n\n")[0])
    p.add_argument("bag", type=Path, help="rosbag2 bag (MCAP or sqlite3)")
    p.add_argument("--domain", type=int, default=0, help="DDS domain id")
    p.add_argument("--rate", type=float, default=1.0, help="playback speed factor (0: as fast as possible)")
    p.add_argument("--topics", nargs="+", default=None, help="only these topics")
    p.add_argument("--wait-for", type=int, default=0, help="subscribers to wait for on the main topics before playing")
    p.add_argument("--wait", type=float, default=10.0, help="seconds to wait for them at most")
    p.add_argument("--linger", type=float, default=1.0, help="seconds to stay up after the last message")
    p.add_argument("--loopback", action="store_true", help="DDS on 127.0.0.1 only")
    p.add_argument("--reliable", action="store_true",
                   help="offer every topic reliable (lossless to reliable subscribers) instead of the recorded QoS")
    p.add_argument("--loop", type=int, default=1, help="play the bag this many times, each pass stamped later")
    p.add_argument("--log", type=Path, default=None, help="write topic, stamp and publish time of every message (JSON lines)")
    return p


def _restamped(msg, shift_ns: int, store):
    """A copy of `msg` with its header stamp `shift_ns` later (messages without a header as they are)."""
    if shift_ns == 0 or not hasattr(msg, "header"):
        return msg
    header = make_header(stamp_ns(msg.header) + shift_ns, msg.header.frame_id, store)
    return dataclasses.replace(msg, header=header)


def _span(stamps: list[int]) -> int:
    """Nanoseconds from a pass's first stamp to one frame period after its last (the median step between
    distinct stamps), so that the next pass continues at the same rate."""
    distinct = sorted(set(stamps))
    steps = sorted(b - a for a, b in zip(distinct, distinct[1:]))
    period = steps[len(steps) // 2] if steps else 1
    return (distinct[-1] - distinct[0] + period) if distinct else 0


def play(bag_path: Path, domain: int, *, rate: float = 1.0, topics: list[str] | None = None, wait_for: int = 0,
         wait: float = 10.0, linger: float = 1.0, loopback: bool = False, reliable: bool = False, loop: int = 1,
         log_path: Path | None = None) -> int:
    """Publish the bag (`loop` times, each pass restamped one span later); returns the number of messages sent.

    With `log_path`, writes one JSON object per message sent: topic, stamp_ns (header stamp as sent, the
    bag's record stamp for messages without a header) and published_ns (wall clock just before publishing).
    """
    if loop < 1:
        raise RefinerError(f"--loop must be >= 1, got {loop}")
    from ..transports.dds_node import DdsNode
    node = DdsNode(domain, loopback=loopback, name="avatarpose_play")
    try:
        reader = BagReader(bag_path).open()
    except BagError as exc:
        raise RefinerError(str(exc)) from exc
    sent = 0
    try:
        available = reader.topics
        names = [t for t in (topics or available) if t in available]
        if missing := sorted(set(topics or []) - set(available)):
            log.warning("not in %s: %s", bag_path, ", ".join(missing))
        for name in names:
            info = available[name]
            qos = next((q for q in (qos_name_of(p) for p in info.qos) if q), None)
            if reliable and qos != "static":
                qos = "reliable"
            node.publisher(name, info.msgtype, qos)
        main = [t for t in names if t.split("/")[-1] in ("keypoints", "image_raw", "compressed", "mask", "camera_info")]
        main = main or names
        deadline = time.monotonic() + wait
        while wait_for and time.monotonic() < deadline and min(node.matched_subscribers(t) for t in main) < wait_for:
            time.sleep(0.05)
        if wait_for and min(node.matched_subscribers(t) for t in main) < wait_for:
            log.warning("only %d subscriber(s) matched after %.1f s; playing anyway",
                        min(node.matched_subscribers(t) for t in main), wait)
        sent_log = []
        first_pass: list[int] = []  # record stamps of the first pass: the span that later passes shift by
        t0_wall, t0_bag, shift = time.monotonic(), None, 0
        for rep in range(loop):
            if rep:
                shift = rep * _span(first_pass)
            for topic, _, stamp, msg in reader.messages(names):
                if rep == 0:
                    first_pass.append(stamp)
                elif topic == "/tf_static":
                    continue  # latched: once is enough
                t0_bag = stamp if t0_bag is None else t0_bag
                if rate > 0:
                    delay = (stamp + shift - t0_bag) / 1e9 / rate - (time.monotonic() - t0_wall)
                    if delay > 0:
                        time.sleep(delay)
                out = _restamped(msg, shift, node.store)
                published = time.time_ns()
                node.publish(topic, out)
                sent += 1
                if log_path is not None:
                    sent_log.append((topic, stamp_ns(out.header) if hasattr(out, "header") else stamp + shift,
                                     published))
        if log_path is not None:
            log_path.write_text("".join(json.dumps({"topic": t, "stamp_ns": s_ns, "published_ns": p_ns}) + "\n"
                                        for t, s_ns, p_ns in sent_log))
        time.sleep(linger)
    finally:
        reader.close()
        node.close()
    return sent


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    try:
        sent = play(args.bag, args.domain, rate=args.rate, topics=args.topics, wait_for=args.wait_for,
                    wait=args.wait, linger=args.linger, loopback=args.loopback,
                    reliable=args.reliable, loop=args.loop, log_path=args.log)
    except RefinerError as exc:
        print(f"refiner play: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt as exc:
        return status_of_signal(signal_of(exc))  # 130 Ctrl-C, 143 kill, as the refiner (avatarpose_ros.exits)
    print(f"published {sent} messages from {args.bag} on DDS domain {args.domain}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
