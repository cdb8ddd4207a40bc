"""ROS4HRI (REP-155) body detectors as the refiner's keypoint input: per camera, the Skeleton2D messages of
one image's bodies gathered into one `HriBodies` set for the synchroniser.

A detector publishes per image an hri_msgs/IdsList on `<ns>/humans/bodies/tracked` and one
hri_msgs/Skeleton2D per listed body on `<ns>/humans/bodies/<body_id>/skeleton2d`, all stamped like the
image, in no guaranteed order. A camera's set for stamp S goes out once its IdsList of S and the skeleton of
every body it lists (of stamp S) are in; when a later stamp completes first, the earlier set goes out with
the bodies it has (the rest counted as missing). Skeletons never listed, or arriving after their set went
out, are dropped and counted. The tracked list stands in the synchroniser for the camera's keypoints, so
images and masks are matched to it as to our PersonKeypoints2DArray. Conversion to pixels happens at
assembly, where the camera's image size is known (`avatarpose_core.rosmsg.hri`).
"""
from __future__ import annotations

import logging
import threading
from collections import Counter
from dataclasses import dataclass, field

from avatarpose_core.capture import PersonKeypoints2D
from avatarpose_core.rosmsg import stamp_ns
from avatarpose_core.rosmsg.hri import body_id_of, body_topic, skeleton_to_keypoints
from avatarpose_core.rosmsg.typestore import HRI_IDS_LIST, HRI_SKELETON_2D

log = logging.getLogger(__name__)
IDS_LIST_TYPE = HRI_IDS_LIST
SKELETON_2D_TYPE = HRI_SKELETON_2D
#: Stamps a camera may have open (tracked list or skeletons still missing) before the oldest is given up.
MAX_OPEN_STAMPS = 64


@dataclass
class HriBodies:
    """One camera image's bodies: `header` of its IdsList, body id -> Skeleton2D, ids listed but not received."""

    header: object
    bodies: dict[str, object]
    missing: list[str] = field(default_factory=list)


@dataclass
class _Open:
    ids: list[str] | None = None
    header: object = None
    bodies: dict[str, object] = field(default_factory=dict)


class HriCollector:
    """Gathers each camera's REP-155 messages into `HriBodies` sets (thread-safe: callbacks may race).

    Args:
        tracked_topics: camera -> its IdsList topic (e.g. "/cam0/humans/bodies/tracked"); the bodies'
            Skeleton2D topics are looked for beside it.
        on_new_body: called with a body's Skeleton2D topic the first time a tracked list names the body, so
            live transports can subscribe to it (its name carries the id: it cannot be known before).
    """

    def __init__(self, tracked_topics: dict[str, str], on_new_body=None):
        self.on_new_body = on_new_body
        self.tracked = {topic: camera for camera, topic in tracked_topics.items()}
        self.bodies_ns = {camera: topic.rsplit("/", 1)[0] for camera, topic in tracked_topics.items()}
        self.dropped: Counter[str] = Counter()   # "camera: why" -> skeletons or lists dropped
        self._open: dict[str, dict[int, _Open]] = {camera: {} for camera in tracked_topics}
        self._done: dict[str, int] = {camera: -1 for camera in tracked_topics}   # newest stamp sent
        self._ids: dict[str, dict[str, int]] = {camera: {} for camera in tracked_topics}
        self._lock = threading.Lock()

    def camera_of_skeleton(self, topic: str) -> tuple[str, str] | None:
        """(camera, body id) when `topic` is a Skeleton2D topic of one of our cameras."""
        for camera, ns in self.bodies_ns.items():
            body = body_id_of(ns, topic)
            if body is not None:
                return camera, body
        return None

    def handles(self, topic: str) -> bool:
        return topic in self.tracked or self.camera_of_skeleton(topic) is not None

    def skeleton_topics(self, available) -> list[str]:
        """The Skeleton2D topics among `available` (a bag's topics) that belong to our cameras."""
        return sorted(t for t in available if self.camera_of_skeleton(t) is not None)

    def feed(self, topic: str, msg) -> list[tuple[str, HriBodies]]:
        """Take one IdsList or Skeleton2D; returns the (tracked topic, HriBodies) sets it completes, oldest first."""
        with self._lock:
            if topic in self.tracked:
                camera, body = self.tracked[topic], None
            else:
                camera, body = self.camera_of_skeleton(topic)
            stamp = stamp_ns(msg.header)
            if stamp <= self._done[camera]:
                self._drop(camera, "arrived after its image's set went out")
                return []
            entry = self._open[camera].setdefault(stamp, _Open())
            if body is None:
                entry.ids, entry.header = [str(i) for i in msg.ids], msg.header
                self._announce(camera, entry.ids)
            else:
                entry.bodies[body] = msg
            return self._ready(camera)

    def flush(self) -> list[tuple[str, HriBodies]]:
        """End of stream: every image still waiting for a body goes out with the bodies it has."""
        with self._lock:
            out = []
            for camera, pending in self._open.items():
                if any(e.ids is not None for e in pending.values()):
                    last = max(s for s, e in pending.items() if e.ids is not None)
                    pending[last].bodies.update({b: None for b in pending[last].ids if b not in pending[last].bodies})
                    out += self._ready(camera)
            return out

    def _announce(self, camera: str, ids: list[str]) -> None:
        known = self._ids[camera]
        for body in ids:
            if body not in known:
                known[body] = len(known)  # the integer person id of this body in this camera
                if self.on_new_body is not None:
                    self.on_new_body(body_topic(self.bodies_ns[camera], body))

    def _ready(self, camera: str) -> list[tuple[str, HriBodies]]:
        pending = self._open[camera]
        complete = [s for s, e in pending.items() if e.ids is not None and set(e.ids) <= set(e.bodies)]
        if not complete and len(pending) > MAX_OPEN_STAMPS:
            complete = [min(pending)]
        if not complete:
            return []
        upto = max(complete)
        out = []
        for stamp in sorted(s for s in pending if s <= upto):
            entry = pending.pop(stamp)
            if entry.ids is None:
                self._drop(camera, "never listed on the tracked topic", len(entry.bodies))
                continue
            unlisted = set(entry.bodies) - set(entry.ids)
            if unlisted:
                self._drop(camera, "not in the tracked list of their image", len(unlisted))
            bodies = {b: entry.bodies[b] for b in entry.ids if entry.bodies.get(b) is not None}
            missing = [b for b in entry.ids if entry.bodies.get(b) is None]
            out.append((self._tracked_topic(camera), HriBodies(entry.header, bodies, missing)))
        self._done[camera] = upto
        return out

    def _tracked_topic(self, camera: str) -> str:
        return next(t for t, c in self.tracked.items() if c == camera)

    def _drop(self, camera: str, why: str, count: int = 1) -> None:
        key = f"{camera}: Skeleton2D {why}"
        if key not in self.dropped:
            log.warning("camera %s: dropping hri_msgs/Skeleton2D messages %s (shown once)", camera, why)
        self.dropped[key] += count

    def keypoints(self, camera: str, bodies: HriBodies, width: int, height: int) -> list[PersonKeypoints2D]:
        """The BODY_25 keypoints of one set; each body id keeps one integer person id per camera.

        Raises:
            RosMsgError: a Skeleton2D is malformed; names its topic.
        """
        ids = self._ids[camera]
        out = []
        for body, msg in bodies.bodies.items():
            person = ids.get(body, -1)
            topic = f"{self.bodies_ns[camera]}/{body}/skeleton2d"
            out.append(skeleton_to_keypoints(msg, width, height, person_id=person, topic=topic))
        return out
