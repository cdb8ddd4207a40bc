"""Build damaged or altered copies of a bag for the bad-input tests (through avatarpose_core.rosmsg)."""
from __future__ import annotations

from collections.abc import Callable, Iterable
from pathlib import Path

from avatarpose_core.rosmsg import BagReader, BagWriter
from avatarpose_core.rosmsg.qos import qos_name_of

Edit = Callable[[str, int, object], Iterable[tuple[str, int, object]]]


def rewrite_bag(src: Path, dst: Path, edit: Edit, *, reorder: Callable[[list], list] | None = None,
                storage: str = "mcap") -> Path:
    """Copy `src` to `dst`, each message through `edit(topic, stamp, msg)` -> the messages to write instead
    (none to drop it); `reorder` may then permute the list of (topic, stamp, msg) before writing."""
    with BagReader(src) as reader:
        topics = reader.topics
        out = [m for topic, _, stamp, msg in reader.messages() for m in edit(topic, stamp, msg)]
    if reorder is not None:
        out = reorder(out)
    with BagWriter(dst, storage=storage) as writer:
        for name, info in topics.items():
            if any(t == name for t, _, _ in out):
                writer.add_topic(name, info.msgtype, qos=next((q for q in map(qos_name_of, info.qos) if q), None))
        for i, (topic, stamp, msg) in enumerate(out):
            writer.write(topic, stamp if reorder is None else 1_700_000_000_000_000_000 + i, msg)
    return dst


def keep(topic, stamp, msg):
    yield topic, stamp, msg


def keypoints_only(edit: Edit) -> Edit:
    """`edit`, with images and masks dropped (a small, fast bag for tests that need no pixels)."""
    def wrapped(topic, stamp, msg):
        if topic.endswith("/image_raw") or topic.endswith("/mask"):
            return []
        return edit(topic, stamp, msg)
    return wrapped
