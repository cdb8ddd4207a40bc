"""The refiner's outputs as ROS messages, handed to a transport's sink `(topic, msgtype, stamp_ns, msg)`.

Every output of a frame is stamped with that frame's input stamp: SMPLPersonArray on <prefix>/people,
skeleton MarkerArray on <prefix>/markers, REP-155 body_<id> frames on /tf, the overlay image on
<prefix>/overlay; per window a DiagnosticArray on /diagnostics. Live transports set a `pacer`
(`pacing.FramePacer`) that spreads a window's frames over time; bag runs publish at once.
"""
from __future__ import annotations

import logging
from collections.abc import Callable

from avatarpose_core.capture import MultiViewFrame
from avatarpose_core.people import PeopleFrame
from avatarpose_core.rosmsg import get_typestore, make_header, people_to_msg, rgb_to_image
from avatarpose_core.rosmsg.cameras import optical_frame
from avatarpose_core.rosmsg.markers import skeleton_markers
from avatarpose_core.rosmsg.tf import body_frames

from .config import RefinerConfig
from .overlay import draw_people
from .pacing import FramePacer
from .topics import output_topics

log = logging.getLogger(__name__)

Sink = Callable[[str, str, int, object], None]


class OutputPublisher:
    """Converts results to messages and hands them to `sink`."""

    def __init__(self, config: RefinerConfig, sink: Sink, *, typestore=None):
        self.config = config
        self.sink = sink
        self.store = typestore or get_typestore()
        self.topics = output_topics(config)
        self.published_frames = 0
        self.pacer: FramePacer | None = None  # set by live transports

    def begin_window(self, stamps_ns: list[int]) -> None:
        """The frames stamped `stamps_ns` are published next (one window's), each with `publish_frame`."""
        if self.pacer is not None:
            self.pacer.begin(stamps_ns)

    def publish_frame(self, frame: MultiViewFrame, people: PeopleFrame) -> None:
        if self.pacer is not None:
            self.pacer.wait()
        stamp, world, store = frame.stamp_ns, self.config.world_frame, self.store
        people = PeopleFrame(index=people.index, stamp_ns=stamp, people=people.people)
        self._send("people", stamp, people_to_msg(people, world, typestore=store))
        self._send("markers", stamp, skeleton_markers(people, world, typestore=store))
        if "tf" in self.topics:
            tf = body_frames(people, world, typestore=store)
            if tf.transforms:
                self._send("tf", stamp, tf)
        if "overlay" in self.topics:
            camera = self._overlay_camera(frame)
            if camera is not None:
                view = frame.views[camera]
                drawn = draw_people(view.image, view.camera, people)
                self._send("overlay", stamp, rgb_to_image(drawn, stamp, optical_frame(camera), typestore=store))
        self.published_frames += 1

    def _overlay_camera(self, frame: MultiViewFrame) -> str | None:
        wanted = self.config.overlay_camera
        names = [n for n, v in frame.views.items() if v.image is not None]
        if wanted == "auto":
            return names[0] if names else None
        return wanted if wanted in names else None

    def publish_diagnostics(self, stamp_ns: int, level: int, message: str, values: dict[str, object]) -> None:
        T = self.store.types
        status = T["diagnostic_msgs/msg/DiagnosticStatus"](
            level=level, name="avatarpose: refiner", message=message, hardware_id=self.config.device,
            values=[T["diagnostic_msgs/msg/KeyValue"](key=str(k), value=str(v)) for k, v in values.items()])
        msg = T["diagnostic_msgs/msg/DiagnosticArray"](header=make_header(stamp_ns, "", self.store), status=[status])
        self._send("diagnostics", stamp_ns, msg)

    def _send(self, role: str, stamp_ns: int, msg) -> None:
        out = self.topics[role]
        self.sink(out.topic, out.msgtype, stamp_ns, msg)
