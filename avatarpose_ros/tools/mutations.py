"""The fuzzer's catalogue of bad messages, each made from a good one as raw CDR bytes.

Two families, by where the bad message can land:
- stray messages (`STRAY`): sent after the frame they were made from is complete, with that frame's stamp
  or an older one (duplicates, out of order, bursts just before an old stamp), an invalid stamp, or one
  far ahead. They reach decoding, the
  intake's checks and the synchroniser, never a new frame.
- frame mutations (`FRAME`): one message of a complete extra frame (stamped between the good frames) is
  replaced, so the set is assembled and the assembler's checks run on it (declared sizes, encodings,
  keypoints, people counts).
Each mutation is `fn(rng, wire, ctx) -> bytes`; a frame mutation's `equivalent` gives the message the
refiner must treat it as (the reference run gets that instead: the image it refuses is one the `joints`
preset never looks at, inf joints are NaN joints, 50 people are the 20 best, a skeleton it refuses is an
empty view). `expect` names the problem kinds (suffixes of ProblemLog
keys) one of which it must be counted as, empty where the result may be harmless (random bytes that still
decode into a usable message, a duplicate that only ever meets its own stale frame).
"""
from __future__ import annotations

import dataclasses
import struct
from dataclasses import dataclass
from typing import Callable

import numpy as np

IMAGE, KEYPOINTS, INFO, TF = ("sensor_msgs/msg/Image", "avatarpose_msgs/msg/PersonKeypoints2DArray",
                              "sensor_msgs/msg/CameraInfo", "tf2_msgs/msg/TFMessage")
SECOND = 1_000_000_000


@dataclass(frozen=True)
class Wire:
    """One message as a transport receives it. With `restamp`, `raw` is `cdr` with its header stamp set to
    `stamp_ns` when asked for (passes of a bag share the bytes of their images)."""

    topic: str
    msgtype: str
    cdr: bytes
    stamp_ns: int  # header stamp (0 for messages without a header)
    restamp: bool = False

    @property
    def raw(self) -> bytes:
        return set_stamp(self.cdr, self.stamp_ns) if self.restamp else self.cdr


@dataclass(frozen=True)
class Mutation:
    name: str
    types: tuple[str, ...]  # message types it applies to
    fn: Callable
    expect: tuple[str, ...]  # problem kinds it may be counted as; empty: it may be harmless
    #: frame mutations: `equivalent(wire, original_wire, ctx) -> bytes`, what the refiner must make of the bad
    #: message, for the reference run (None: the bad bytes themselves, whatever becomes of them)
    equivalent: Callable | None = None


def set_stamp(raw: bytes, stamp_ns: int) -> bytes:
    """`raw` with its header stamp (the first field of every stamped message: CDR offset 4) replaced."""
    sec, nanosec = divmod(stamp_ns, SECOND)
    return raw[:4] + struct.pack("<iI", sec, nanosec) + raw[12:]


def _edit(ctx, wire: Wire, change: Callable) -> bytes:
    store = ctx.store
    msg = store.deserialize_cdr(wire.raw, wire.msgtype)
    msg = change(msg) or msg
    return bytes(store.serialize_cdr(msg, wire.msgtype))


def _replace(msg, **fields):
    return dataclasses.replace(msg, **fields)


# -- stray ---------------------------------------------------------------------------------------------
def random_bytes(rng, wire, ctx) -> bytes:
    """1-16 bytes overwritten after the header stamp (lengths, strings, values: anything)."""
    raw = bytearray(wire.raw)
    start = 12 if wire.stamp_ns else 4
    for _ in range(int(rng.integers(1, 17))):
        raw[int(rng.integers(start, len(raw)))] = int(rng.integers(0, 256))
    return bytes(raw)


def truncated(rng, wire, ctx) -> bytes:
    return wire.raw[: int(rng.integers(0, len(wire.raw)))]


def not_cdr(rng, wire, ctx) -> bytes:
    raw = rng.integers(0, 256, int(rng.integers(0, 64)), dtype=np.uint8).tobytes()
    return (b"\x07" + raw[1:]) if raw else raw  # never a valid encapsulation header


def duplicate(rng, wire, ctx) -> bytes:
    return wire.raw


def out_of_order(rng, wire, ctx) -> bytes:
    older = ctx.good_stamps[: max(1, ctx.frame_index)]
    return set_stamp(wire.raw, int(older[int(rng.integers(0, len(older)))]))


def stamp_burst(rng, wire, ctx) -> bytes:
    """Just before an older frame's stamp, within the slop of it (many of these on many topics are what
    made the synchroniser's combination search exponential)."""
    older = ctx.good_stamps[: max(1, ctx.frame_index)]
    return set_stamp(wire.raw, int(older[int(rng.integers(0, len(older)))]) - int(rng.integers(0, 9_000_000)))


def bad_stamp(rng, wire, ctx) -> bytes:
    sec, nanosec = divmod(wire.stamp_ns, SECOND)
    sec, nanosec = (-int(rng.integers(1, 2**31)), nanosec) if rng.random() < 0.5 else (sec, int(rng.integers(SECOND, 2**32)))
    return wire.raw[:4] + struct.pack("<iI", sec, nanosec) + wire.raw[12:]


def far_future(rng, wire, ctx) -> bytes:
    room = 2**31 - 1 - wire.stamp_ns // SECOND  # Time.sec is an int32
    return set_stamp(wire.raw, wire.stamp_ns + int(rng.integers(10**3, max(room, 10**3 + 1))) * SECOND)


def nonfinite_camera_info(rng, wire, ctx) -> bytes:
    def change(msg):
        k, d = np.array(msg.k), np.array(msg.d)
        target = k if rng.random() < 0.6 or d.size == 0 else d
        target[int(rng.integers(0, target.size))] = [np.nan, np.inf, -np.inf][int(rng.integers(0, 3))]
        return _replace(msg, k=k, d=d)
    return _edit(ctx, wire, change)


def unreachable_frame(rng, wire, ctx) -> bytes:
    return _edit(ctx, wire, lambda m: _replace(m, header=_replace(m.header, frame_id=f"nowhere_{int(rng.integers(1e6))}")))


def _first_transform(msg, rng, change):
    transforms = list(msg.transforms)
    i = int(rng.integers(0, len(transforms)))
    transforms[i] = change(transforms[i])
    return _replace(msg, transforms=transforms)


def nonfinite_tf(rng, wire, ctx) -> bytes:
    bad = [np.nan, np.inf][int(rng.integers(0, 2))]

    def change(ts):
        tr = ts.transform
        if rng.random() < 0.5:
            return _replace(ts, transform=_replace(tr, translation=_replace(tr.translation, x=bad)))
        return _replace(ts, transform=_replace(tr, rotation=_replace(tr.rotation, w=bad)))
    return _edit(ctx, wire, lambda m: _first_transform(m, rng, change))


def tf_second_parent(rng, wire, ctx) -> bytes:
    return _edit(ctx, wire, lambda m: _first_transform(
        m, rng, lambda ts: _replace(ts, header=_replace(ts.header, frame_id="elsewhere"))))


def tf_changed(rng, wire, ctx) -> bytes:
    def change(ts):
        tr = ts.transform
        return _replace(ts, transform=_replace(tr, translation=_replace(tr.translation, z=tr.translation.z + 0.5)))
    return _edit(ctx, wire, lambda m: _first_transform(m, rng, change))


def tf_cycle(rng, wire, ctx) -> bytes:
    def change(msg):
        a, b = msg.transforms[0], msg.transforms[0]
        loop_a = _replace(a, header=_replace(a.header, frame_id="loop_b"), child_frame_id="loop_a")
        loop_b = _replace(b, header=_replace(b.header, frame_id="loop_a"), child_frame_id="loop_b")
        return _replace(msg, transforms=[*msg.transforms, loop_a, loop_b])
    return _edit(ctx, wire, change)


# -- frame mutations -------------------------------------------------------------------------------------
def huge_image(rng, wire, ctx) -> bytes:
    """100000 x 100000 declared over the original data: refused before anything is allocated."""
    return _edit(ctx, wire, lambda m: _replace(m, width=100_000, height=100_000, step=100_000 * (m.step // m.width)))


def wrong_size_image(rng, wire, ctx) -> bytes:
    """A consistent image of another size than its camera's."""
    def change(m):
        channels = m.step // m.width
        w, h = m.width // 2, m.height // 2
        return _replace(m, width=w, height=h, step=w * channels, data=np.zeros(w * h * channels, np.uint8))
    return _edit(ctx, wire, change)


def encoding_mismatch(rng, wire, ctx) -> bytes:
    """An encoding that does not match the data (or is not supported)."""
    choice = int(rng.integers(0, 4))
    def change(m):
        if choice == 0:  # another channel count, rows of its own width: the data length disagrees
            encoding, channels = ("mono8", 1) if m.encoding != "mono8" else ("rgb8", 3)
            return _replace(m, encoding=encoding, step=m.width * channels)
        if choice == 1:
            return _replace(m, encoding="yuv422")
        if choice == 2:
            return _replace(m, encoding="16UC1")  # not a colour image / not a mask
        return _replace(m, data=np.array(m.data[: len(m.data) // 2]))  # data shorter than height * step
    return _edit(ctx, wire, change)


def nonfinite_keypoints(rng, wire, ctx) -> bytes:
    def change(m):
        people = []
        for p in m.people:
            x, y, score = (np.array(v, np.float32) for v in (p.x, p.y, p.score))
            for arr in (x, y, score):
                idx = rng.integers(0, arr.size, int(rng.integers(1, 6))) if arr.size else []
                arr[idx] = [np.nan, np.inf, -np.inf][int(rng.integers(0, 3))]
            people.append(_replace(p, x=x, y=y, score=score))
        return _replace(m, people=people)
    return _edit(ctx, wire, change)


def zero_people(rng, wire, ctx) -> bytes:
    return _edit(ctx, wire, lambda m: _replace(m, people=[]))


def fifty_people(rng, wire, ctx) -> bytes:
    def change(m):
        T = ctx.store.types
        joints = len(m.people[0].x) if m.people else 25
        people = [T["avatarpose_msgs/msg/PersonKeypoints2D"](
            person_id=-1, x=rng.uniform(0, m.image_width or 256, joints).astype(np.float32),
            y=rng.uniform(0, m.image_height or 192, joints).astype(np.float32),
            score=rng.uniform(0, 1, joints).astype(np.float32)) for _ in range(50)]
        return _replace(m, people=people)
    return _edit(ctx, wire, change)


def wrong_skeleton(rng, wire, ctx) -> bytes:
    choice = int(rng.integers(0, 3))
    def change(m):
        if choice == 0:
            return _replace(m, skeleton="no_such_skeleton")
        if choice == 1:
            return _replace(m, skeleton="coco17" if m.skeleton != "coco17" else "body25")
        people = [_replace(p, x=np.array(p.x[:7]), y=np.array(p.y[:7]), score=np.array(p.score[:7])) for p in m.people]
        return _replace(m, people=people)
    return _edit(ctx, wire, change)


# -- what the refiner must make of a frame mutation ----------------------------------------------------------
def original(bad: Wire, good: Wire, ctx) -> bytes:
    """An image the stage never reads: refused or not, the people are those of the good one."""
    return good.raw


def no_people(bad: Wire, good: Wire, ctx) -> bytes:
    return zero_people(None, good, ctx)


def inf_as_missing(bad: Wire, good: Wire, ctx) -> bytes:
    def change(m):
        people = []
        for p in m.people:
            x, y, score = (np.array(v, np.float32) for v in (p.x, p.y, p.score))
            x[np.isinf(x)], y[np.isinf(y)] = np.nan, np.nan
            score[~np.isfinite(score) | (score < 0)] = 0.0
            people.append(_replace(p, x=x, y=y, score=score))
        return _replace(m, people=people)
    return _edit(ctx, bad, change)


def best_people(bad: Wire, good: Wire, ctx) -> bytes:
    def change(m):
        order = sorted(range(len(m.people)), key=lambda i: -float(np.sum(m.people[i].score)))
        keep = sorted(order[: ctx.max_people])
        return _replace(m, people=[m.people[i] for i in keep])
    return _edit(ctx, bad, change)


ANY = (IMAGE, KEYPOINTS, INFO, TF)
STAMPED = (IMAGE, KEYPOINTS, INFO)
STRAY = [
    Mutation("random_bytes", ANY, random_bytes, ()),
    Mutation("truncated", ANY, truncated, ()),
    Mutation("not_cdr", ANY, not_cdr, ("undecodable",)),
    Mutation("duplicate", STAMPED, duplicate, ()),
    Mutation("out_of_order", STAMPED, out_of_order, ()),
    Mutation("stamp_burst", STAMPED, stamp_burst, ()),
    Mutation("bad_stamp", (IMAGE, KEYPOINTS), bad_stamp, ("bad stamp",)),
    Mutation("far_future", (IMAGE, KEYPOINTS), far_future, ("stamp jump",)),
    Mutation("nonfinite_camera_info", (INFO,), nonfinite_camera_info, ("bad",)),
    Mutation("unreachable_frame", (INFO,), unreachable_frame, ("unreachable frame",)),
    Mutation("nonfinite_tf", (TF,), nonfinite_tf, ("bad",)),
    Mutation("tf_second_parent", (TF,), tf_second_parent, ("bad",)),
    Mutation("tf_changed", (TF,), tf_changed, ("changed",)),
    Mutation("tf_cycle", (TF,), tf_cycle, ("bad",)),
]
FRAME = [
    Mutation("huge_image", (IMAGE,), huge_image, ("decode",), original),
    Mutation("wrong_size_image", (IMAGE,), wrong_size_image, ("size",), original),
    Mutation("encoding_mismatch", (IMAGE,), encoding_mismatch, ("decode",), original),
    Mutation("nonfinite_keypoints", (KEYPOINTS,), nonfinite_keypoints, ("non-finite",), inf_as_missing),
    Mutation("zero_people", (KEYPOINTS,), zero_people, ()),
    Mutation("fifty_people", (KEYPOINTS,), fifty_people, ("too many people",), best_people),
    Mutation("wrong_skeleton", (KEYPOINTS,), wrong_skeleton, ("skeleton", "joints"), no_people),
    Mutation("random_bytes", (IMAGE, KEYPOINTS), random_bytes, ()),
]
