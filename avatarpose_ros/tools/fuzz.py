"""Fuzz the refiner where the transports enter it: raw CDR bytes -> RefinerPipeline.feed_cdr (the DDS
transport's path: decode, intake checks, synchroniser, assembly, stages).

    python -m avatarpose_ros.tools.fuzz --messages 10000 [--seed 0] [--bag bags/handshake_18_01_19_01]

The clean stream is a bag's frames (keypoints, images, masks, camera_info; /tf_static first) played in
passes, each pass restamped after the last and followed by a gap of a few frame periods. The fuzzed
stream adds `--messages` bad messages (tools/mutations.py): stray ones after each good frame (stale,
duplicate, invalid or leaping stamps, bytes that do not decode, bad /tf_static and CameraInfo) and extra
frames in the gaps with bad content (100000 x 100000 images, encodings that do not match the data,
NaN/inf keypoints, zero or 50 people, wrong skeletons, random bytes). The reference run gets the clean
stream plus the same extra frames with each bad message replaced by what the refiner must make of it
(tracking carries state from frame to frame, so a frame's people depend on the frames before it). Both
go through a pipeline at the init stage (`joints` preset, one frame a window); the report checks that
nothing raised or stalled, that every bad message of a kind that must be refused was counted under that
kind, that each kind was warned about once, and that the people of every good frame (and of every
extra frame) equal the reference run's: track ids and joints exactly. JSON on the last line.
"""
from __future__ import annotations

import argparse
import json
import logging
import sys
import time
from collections import Counter, defaultdict
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from avatarpose_core.rosmsg import BagReader, get_typestore

from ..config import RefinerConfig
from ..pipeline import RefinerPipeline
from .mutations import FRAME, STRAY, TF, Wire

REPO = Path(__file__).resolve().parents[2]
SAMPLE_BAG = REPO / "bags" / "handshake_18_01_19_01"
GAP_FRAMES = 14  # frame periods between passes (under camera_timeout); the extra (bad) frames go there


@dataclass
class CleanCapture:
    """A bag's inputs as CDR: the /tf_static messages and, per frame stamp, its messages in bag order."""

    cameras: list[str]
    tf: list[Wire]
    frames: list[list[Wire]]
    stamps: list[int]
    period: int


def load_clean(bag: Path = SAMPLE_BAG, frames: int | None = None) -> CleanCapture:
    """The refiner's input topics of `bag` (its first `frames` frames), re-serialised with our typestore."""
    store = get_typestore()
    config = RefinerConfig()
    tf, by_stamp = [], defaultdict(list)
    with BagReader(bag) as reader:
        cameras = sorted({t.split("/")[1] for t in reader.topics if t.endswith("/keypoints")})
        wanted = [t for t in reader.topics if t == "/tf_static" or t.split("/")[-1] in
                  (config.keypoints_topic, config.image_topic, config.mask_topic, config.camera_info_topic)]
        for topic, msgtype, _, msg in reader.messages(wanted):
            raw = bytes(store.serialize_cdr(msg, msgtype))
            if msgtype == TF:
                tf.append(Wire(topic, msgtype, raw, 0))
            else:
                stamp = int(msg.header.stamp.sec) * 10**9 + int(msg.header.stamp.nanosec)
                by_stamp[stamp].append(Wire(topic, msgtype, raw, stamp))
    stamps = sorted(by_stamp)[:frames]
    period = int(np.median(np.diff(stamps))) if len(stamps) > 1 else 33_333_333
    return CleanCapture(cameras, tf, [by_stamp[s] for s in stamps], stamps, period)


@dataclass
class Context:
    """What a mutation may look at: the typestore and the good stamps sent so far."""

    store: object
    max_people: int
    good_stamps: list[int] = field(default_factory=list)
    frame_index: int = 0


@dataclass
class Injected:
    mutation: str
    topic: str
    expect: tuple[str, ...]
    in_frame: bool = False  # one message of an extra frame (else a stray message)


@dataclass
class Streams:
    clean: list[Wire]
    fuzzed: list[Wire]
    good_stamps: list[int]
    bad_frames: list[int]
    injected: list[Injected]


def _restamp(wire: Wire, shift: int) -> Wire:
    return wire if shift == 0 or wire.stamp_ns == 0 else Wire(wire.topic, wire.msgtype, wire.cdr,
                                                              wire.stamp_ns + shift, restamp=True)


def build_streams(capture: CleanCapture, messages: int, *, passes: int, seed: int = 0) -> Streams:
    """The clean stream and the fuzzed one with `messages` bad messages (see the module docstring)."""
    rng = np.random.default_rng(seed)
    ctx = Context(get_typestore(), RefinerConfig().max_people)
    span = (len(capture.stamps) + GAP_FRAMES) * capture.period
    clean, fuzzed, injected, bad_frames = list(capture.tf), list(capture.tf), [], []
    per_pass = [messages // passes + (p < messages % passes) for p in range(passes)]
    synced = lambda frame: [w for w in frame if not w.topic.endswith("camera_info")]  # noqa: E731
    for p in range(passes):
        frames = [[_restamp(w, p * span) for w in frame] for frame in capture.frames]
        budget = per_pass[p]
        # extra frames in the gap after the pass, each a copy of the pass's last frame with bad content
        gap_items: list[list[Wire]] = []
        for g in range(GAP_FRAMES - 1):
            if budget <= len(frames) or budget <= 0:
                break  # keep at least one stray message per good frame
            stamp = frames[-1][0].stamp_ns + (g + 1) * capture.period
            template = [_restamp(w, stamp - w.stamp_ns) for w in synced(frames[-1])]
            reference = list(template)
            picks = [m for m in FRAME if m.name == "random_bytes"] if rng.random() < 0.25 else \
                [m for m in FRAME if m.name != "random_bytes"]
            count = 1 if picks[0].name == "random_bytes" else int(rng.integers(1, 4))
            count = min(count, budget - len(frames))
            targets = rng.permutation(len(template))
            chosen = 0
            for i in targets:
                if chosen == count:
                    break
                options = [m for m in picks if template[i].msgtype in m.types]
                if not options:
                    continue
                mutation = options[int(rng.integers(0, len(options)))]
                w = template[i]
                template[i] = Wire(w.topic, w.msgtype, mutation.fn(rng, w, ctx), w.stamp_ns)
                if mutation.equivalent is not None:
                    reference[i] = Wire(w.topic, w.msgtype, mutation.equivalent(template[i], w, ctx), w.stamp_ns)
                else:
                    reference[i] = template[i]
                injected.append(Injected(mutation.name, w.topic, mutation.expect, in_frame=True))
                chosen += 1
            budget -= chosen
            bad_frames.append(stamp)
            gap_items.append((template, reference))
        strays = [budget // len(frames) + (k < budget % len(frames)) for k in range(len(frames))]
        for k, frame in enumerate(frames):
            clean.extend(frame)
            fuzzed.extend(frame)
            ctx.good_stamps.append(frame[0].stamp_ns)
            ctx.frame_index = len(ctx.good_stamps)
            sources = [w for f in frames[: k + 1] for w in f]
            for _ in range(strays[k]):
                mutation = STRAY[int(rng.integers(0, len(STRAY)))]
                pool = capture.tf if mutation.types == (TF,) else [w for w in sources if w.msgtype in mutation.types]
                if not pool:
                    pool, mutation = sources, STRAY[0]
                w = pool[int(rng.integers(0, len(pool)))]
                fuzzed.append(Wire(w.topic, w.msgtype, mutation.fn(rng, w, ctx), w.stamp_ns))
                injected.append(Injected(mutation.name, w.topic, mutation.expect))
        for template, reference in gap_items:
            fuzzed.extend(template)
            clean.extend(reference)
    return Streams(clean, fuzzed, ctx.good_stamps, bad_frames, injected)


class _WarningCounter(logging.Handler):
    def __init__(self) -> None:
        super().__init__(logging.WARNING)
        self.texts: Counter[str] = Counter()

    def emit(self, record: logging.LogRecord) -> None:
        self.texts[record.getMessage()] += 1


def run_stream(stream: list[Wire], cameras: list[str], config: RefinerConfig | None = None):
    """Feed `stream` through a pipeline inline; returns (pipeline, seconds, slowest feed in seconds)."""
    config = (config or RefinerConfig(preset="joints", window=1, stride=1)).replace(cameras=cameras)
    pipeline = RefinerPipeline(config, lambda *a: None, threaded=False, block=True, keep_results=True)
    start, slowest = time.perf_counter(), 0.0
    for wire in stream:
        t = time.perf_counter()
        pipeline.feed_cdr(wire.topic, wire.msgtype, wire.raw)
        slowest = max(slowest, time.perf_counter() - t)
    pipeline.finish()
    return pipeline, time.perf_counter() - start, slowest


def compare_people(reference: RefinerPipeline, fuzzed: RefinerPipeline, stamps: list[int]) -> list[int]:
    """Stamps among `stamps` whose published people differ (count, track ids, joints exactly, NaN = NaN)."""
    a = {f.stamp_ns: f.people for f in reference.results}
    b = {f.stamp_ns: f.people for f in fuzzed.results}
    differ = []
    for stamp in stamps:
        pa, pb = a.get(stamp), b.get(stamp)
        if (pa is None) != (pb is None) or (pa is not None and (
                [p.track_id for p in pa] != [p.track_id for p in pb]
                or not all(np.array_equal(x.joints, y.joints, equal_nan=True) for x, y in zip(pa, pb)))):
            differ.append(stamp)
    return differ


def fuzz(messages: int, *, seed: int = 0, bag: Path = SAMPLE_BAG, passes: int | None = None,
         frames: int | None = None, capture: CleanCapture | None = None, show_warnings: bool = False) -> dict:
    """Run the clean and the fuzzed stream; the report (see the module docstring)."""
    capture = capture or load_clean(bag, frames)
    passes = passes or max(1, round(messages / 400))
    streams = build_streams(capture, messages, passes=passes, seed=seed)
    clean, clean_s, _ = run_stream(streams.clean, capture.cameras)
    warnings, intake_log = _WarningCounter(), logging.getLogger("avatarpose_ros.intake")
    saved = intake_log.level, intake_log.propagate
    intake_log.addHandler(warnings)
    intake_log.setLevel(logging.WARNING)
    intake_log.propagate = show_warnings
    try:
        fuzzed, fuzz_s, slowest = run_stream(streams.fuzzed, capture.cameras)
    finally:
        intake_log.removeHandler(warnings)
        intake_log.level, intake_log.propagate = saved
    counts = fuzzed.problems.counts
    shortfall = {}
    groups: dict[frozenset, int] = Counter(frozenset(f"{i.topic}: {e}" for e in i.expect) for i in streams.injected
                                           if i.expect)
    for keys, sent in groups.items():
        counted = sum(counts.get(k, 0) for k in keys)
        if counted < sent:
            shortfall[" | ".join(sorted(keys))] = {"sent": sent, "counted": counted}
    mismatched = compare_people(clean, fuzzed, streams.good_stamps)
    bad_mismatched = compare_people(clean, fuzzed, streams.bad_frames)
    published = {f.stamp_ns for f in fuzzed.results}
    once = {text: n for text, n in warnings.texts.items() if "shown once" in text}  # ProblemLog's warnings
    return {
        "messages": len(streams.injected), "seed": seed, "passes": passes, "good_frames": len(streams.good_stamps),
        "good_frames_equal": len(streams.good_stamps) - len(mismatched), "mismatched_frames": mismatched[:20],
        "clean_frames_published": len(set(streams.good_stamps) & {f.stamp_ns for f in clean.results}),
        "in_extra_frames": sum(i.in_frame for i in streams.injected), "bad_frames_sent": len(streams.bad_frames),
        "bad_frames_processed": len(published & set(streams.bad_frames)),
        "bad_frames_as_reference": len(streams.bad_frames) - len(bad_mismatched),
        "mutations": dict(sorted(Counter(i.mutation for i in streams.injected).items())),
        "problems": dict(sorted(counts.items())), "problem_kinds": len(counts),
        "kinds_warned_once": len(once) == len(counts) and all(n == 1 for n in once.values()),
        "uncounted": shortfall, "out_of_order_sets": fuzzed.stats.out_of_order,
        "sync_evicted": fuzzed._sync.stats.evicted, "seconds_clean": round(clean_s, 2),
        "seconds_fuzzed": round(fuzz_s, 2), "slowest_feed_s": round(slowest, 3),
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m avatarpose_ros.tools.fuzz", description=__doc__.split("\n\n")[0])
    p.add_argument("--messages", type=int, default=10_000, help="bad messages to send")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--bag", type=Path, default=SAMPLE_BAG, help="the clean stream (a capture bag)")
    p.add_argument("--passes", type=int, default=None, help="passes of the bag (default: one per 400 messages)")
    p.add_argument("--show-warnings", action="store_true", help="print the refiner's warning of each problem kind")
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.ERROR, format="%(levelname)s %(name)s: %(message)s")
    report = fuzz(args.messages, seed=args.seed, bag=args.bag, passes=args.passes, show_warnings=args.show_warnings)
    ok = (not report["uncounted"] and report["good_frames_equal"] == report["good_frames"] == report["clean_frames_published"]
          and report["bad_frames_as_reference"] == report["bad_frames_sent"] and report["kinds_warned_once"])
    report["ok"] = ok
    print(json.dumps(report))
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
