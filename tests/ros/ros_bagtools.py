"""Build damaged or altered copies of a bag for the bad-input tests (through avatarpose_core.rosmsg)."""
from __future__ import annotations

from collections.abc import Callable, Iterable
from pathlib import Path

from avatarpose_core.rosmsg import BagReader, BagWriter
from avatarpose_core.rosmsg.qos import qos_name_of
from mcap_rewrite import rechunk_zstd  # noqa: F401  (re-exported for the ros tests)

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


def as_rep155_detector(drop=(), body_id=None) -> Edit:
    """Each /camN/keypoints replaced as a ROS4HRI (REP-155) body detector publishes them: an hri_msgs/IdsList
    on /camN/humans/bodies/tracked, then one hri_msgs/Skeleton2D per body on
    /camN/humans/bodies/<id>/skeleton2d. `body_id(camera, stamp, i)` names the i-th body (default: stable
    per camera and index, as a tracking detector's); bodies (camera, stamp, id) in `drop` are left out."""
    from avatarpose_core.rosmsg import keypoints_from_msg
    from avatarpose_core.rosmsg.hri import body_topic, ids_list, keypoints_to_skeleton

    name = body_id or (lambda camera, stamp, i: f"{camera}b{i}")

    def edit(topic, stamp, msg):
        if not topic.endswith("/keypoints"):
            yield topic, stamp, msg
            return
        camera = topic.split("/")[1]
        ns = f"/{camera}/humans/bodies"
        people = keypoints_from_msg(msg)
        ids = [name(camera, stamp, i) for i in range(len(people))]
        yield f"{ns}/tracked", stamp, ids_list(ids, stamp, msg.header.frame_id)  # the list before the bodies
        for body, person in zip(ids, people):
            if (camera, stamp, body) not in drop:
                yield body_topic(ns, body), stamp, keypoints_to_skeleton(
                    person, stamp, msg.header.frame_id, msg.image_width, msg.image_height)
    return edit
