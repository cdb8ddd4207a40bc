"""What the refiner subscribes to, and turning one synchronised set of messages into a MultiViewFrame.

Calibration: CameraInfo (per camera, each change in force from its stamp) plus /tf_static, or an OpenCV
calibration folder.
Images, masks and keypoints are synchronised. A view whose image or mask cannot be used (unsupported
encoding, declared size not matching its CameraInfo: checked before any pixel is decoded) keeps its
keypoints; keypoints of a skeleton the init stage cannot use, or of another skeleton than the stream's, are
skipped; inf coordinates and bad scores are missing joints; beyond `max_people` detections a view keeps the
highest scoring. Each problem is logged once per kind and counted, so a bad stream degrades the output
instead of stopping it.
"""
from __future__ import annotations

import logging
import threading
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

from avatarpose_core.cameras import Camera, read_opencv_calibration
from avatarpose_core.capture import CaptureError, MultiViewFrame, ViewFrame
from avatarpose_core.people import PeopleFrame
from avatarpose_core.rosmsg import stamp_ns as header_stamp
from avatarpose_core.rosmsg import (RosMsgError, cameras_from_ros, compressed_size, compressed_to_rgb, image_size,
                                    image_to_mask, image_to_rgb, keypoints_from_msg, nonfinite_joints, people_from_msg)

from .config import RefinerConfig
from .errors import RefinerError
from .intake import ProblemLog

log = logging.getLogger(__name__)

KEYPOINTS_TYPE = "avatarpose_msgs/msg/PersonKeypoints2DArray"
PEOPLE_TYPE = "avatarpose_msgs/msg/SMPLPersonArray"
IMAGE_TYPE = "sensor_msgs/msg/Image"
COMPRESSED_TYPE = "sensor_msgs/msg/CompressedImage"
CAMERA_INFO_TYPE = "sensor_msgs/msg/CameraInfo"
TF_TYPE = "tf2_msgs/msg/TFMessage"


@dataclass(frozen=True)
class CameraStreams:
    """The topics of one camera namespace; `image`/`mask` empty when not subscribed."""

    camera: str
    keypoints: str
    image: str
    mask: str
    camera_info: str

    @property
    def image_type(self) -> str:
        return COMPRESSED_TYPE if self.image.rstrip("/").endswith("compressed") else IMAGE_TYPE

    @property
    def synced(self) -> list[str]:
        """The synchronised topics of this camera, keypoints first."""
        return [t for t in (self.keypoints, self.image, self.mask) if t]


def camera_streams(config: RefinerConfig, camera: str, *, has_topic=lambda topic: True) -> CameraStreams:
    """The topics of `camera` per `config`; optional streams absent per `has_topic` are left out."""
    def opt(enabled: bool, suffix: str) -> str:
        topic = config.topic(camera, suffix)
        return topic if enabled and has_topic(topic) else ""
    keypoints = config.topic(camera, config.keypoints_topic) if not config.people_in_topic else ""
    return CameraStreams(camera, keypoints, opt(config.use_images, config.image_topic),
                         opt(config.use_masks, config.mask_topic), config.topic(camera, config.camera_info_topic))


MAX_CALIBRATIONS = 8  # CameraInfo changes kept per camera (frames older than the oldest kept use it)


def _info_key(msg) -> tuple:
    """What of a CameraInfo makes a camera: size, model, intrinsics, frame (not the stamp)."""
    return (int(msg.width), int(msg.height), str(msg.distortion_model), tuple(map(float, msg.k)),
            tuple(map(float, msg.d)), tuple(map(float, msg.p)), str(msg.header.frame_id))


def _describe_change(old, new) -> str:
    parts = []
    if (old.width, old.height) != (new.width, new.height):
        parts.append(f"size {old.width}x{old.height} -> {new.width}x{new.height}")
    if tuple(old.k) != tuple(new.k):
        parts.append(f"K (fx, fy, cx, cy) ({old.k[0]:g}, {old.k[4]:g}, {old.k[2]:g}, {old.k[5]:g}) -> "
                     f"({new.k[0]:g}, {new.k[4]:g}, {new.k[2]:g}, {new.k[5]:g})")
    if tuple(old.d) != tuple(new.d) or old.distortion_model != new.distortion_model:
        parts.append("distortion")
    if old.header.frame_id != new.header.frame_id:
        parts.append(f"frame {old.header.frame_id!r} -> {new.header.frame_id!r}")
    return ", ".join(parts) or "projection matrix"


@dataclass
class Calibration:
    """Cameras known so far: from a calibration folder, or CameraInfo + /tf_static as they arrive.

    Calibration may come late (a camera is calibrated from the moment both its CameraInfo and its pose
    are there) and may change: a CameraInfo that differs from the camera's last one (size, intrinsics)
    applies from its stamp on, with one warning per change. Thread-safe: messages come in on transport
    threads while frames are assembled on the worker.
    """

    world_frame: str = "world"
    fixed: dict[str, Camera] | None = None
    infos: dict[str, list] = field(default_factory=dict)   # camera -> [(stamp_ns, CameraInfo)], by stamp
    tf_static: list = field(default_factory=list)
    changes: list[tuple[str, int, str]] = field(default_factory=list)  # (camera, stamp_ns, what changed)
    _cameras: dict[tuple[str, int], Camera] = field(default_factory=dict)
    _lock: threading.Lock = field(default_factory=threading.Lock, repr=False, compare=False)

    @classmethod
    def from_folder(cls, folder: str | Path, world_frame: str = "world") -> Calibration:
        folder = Path(folder)
        intri, extri = folder / "intri.yml", folder / "extri.yml"
        if not intri.is_file() or not extri.is_file():
            raise RefinerError(f"calibration {folder}: expected intri.yml and extri.yml in it")
        try:
            cameras = read_opencv_calibration(intri, extri)
        except Exception as exc:  # CalibrationError, OSError
            raise RefinerError(f"calibration {folder}: {exc}") from exc
        return cls(world_frame=world_frame, fixed=cameras)

    def add_camera_info(self, camera: str, msg) -> None:
        """Store `msg` if it is the camera's first or differs from the one in force at its stamp."""
        stamp = header_stamp(msg.header)
        with self._lock:
            history = self.infos.setdefault(camera, [])
            current = self._at(history, stamp)
            if current is not None and _info_key(current) == _info_key(msg):
                return
            if current is not None:
                what = _describe_change(current, msg)
                self.changes.append((camera, stamp, what))
                log.warning("camera %s: camera_info changed at stamp %d ns (%s); applied from that stamp on",
                            camera, stamp, what)
            history.append((stamp, msg))
            history.sort(key=lambda item: item[0])
            del history[:-MAX_CALIBRATIONS]  # a flapping driver must not grow it without end
            for key in [k for k in self._cameras if k[0] == camera]:
                del self._cameras[key]

    def add_tf_static(self, msg) -> None:
        with self._lock:
            self.tf_static.append(msg)
            self._cameras.clear()

    @staticmethod
    def _at(history: list, stamp_ns: int | None):
        """The CameraInfo in force at `stamp_ns` (the newest not after it; the first one before any)."""
        if not history:
            return None
        if stamp_ns is None:
            return history[-1][1]
        older = [msg for stamp, msg in history if stamp <= stamp_ns]
        return older[-1] if older else history[0][1]

    def camera(self, name: str, stamp_ns: int | None = None) -> Camera | None:
        """The calibrated camera `name` at `stamp_ns` (default: the latest calibration), or None while its
        CameraInfo or its /tf_static pose is missing."""
        if self.fixed is not None:
            return self.fixed.get(name)
        with self._lock:
            info = self._at(self.infos.get(name, []), stamp_ns)
            if info is None or not self.tf_static:
                return None
            key = (name, id(info))
            if key not in self._cameras:
                try:
                    self._cameras[key] = cameras_from_ros({name: info}, self.tf_static, self.world_frame)[name]
                except RosMsgError as exc:
                    log.debug("camera %s not calibrated yet: %s", name, exc)
                    return None
            return self._cameras[key]

    def missing_reason(self, name: str) -> str:
        if self.fixed is not None:
            return f"camera {name!r} is not in the calibration folder (it has {', '.join(self.fixed)})"
        with self._lock:
            info = self._at(self.infos.get(name, []), None)
            tf_static = list(self.tf_static)
        if info is None:
            return f"no usable CameraInfo received for camera {name!r} (refused ones are named in the warnings)"
        if not tf_static:
            return "no /tf_static received yet"
        try:
            cameras_from_ros({name: info}, tf_static, self.world_frame)
        except RosMsgError as exc:
            return str(exc)
        return f"no /tf_static received for camera {name!r}"


class FrameAssembler:
    """Synchronised message sets -> MultiViewFrame (and upstream PeopleFrame when people come in)."""

    def __init__(self, streams: dict[str, CameraStreams], calibration: Calibration, people_in_topic: str = "", *,
                 hri=None, problems: ProblemLog | None = None, max_people: int = 20):
        self.streams = streams
        self.hri = hri  # an HriCollector when keypoints come from ROS4HRI body detectors
        self.calibration = calibration
        self.people_in_topic = people_in_topic
        self.max_people = max_people
        self.problem_log = problems if problems is not None else ProblemLog()
        self.problems: Counter[str] = self.problem_log.counts  # "topic: what" -> occurrences
        self.problem_text: dict[str, str] = self.problem_log.text  # "topic: what" -> the message of its first occurrence
        self.skeleton: str | None = None  # the stream's, fixed by the first keypoints used
        from avatarpose_core.init.initialiser import SKELETON_JOINTS
        self._joints = dict(SKELETON_JOINTS)  # skeleton -> joints, those the init stage can use

    def _problem(self, key: str, text: str) -> None:
        self.problem_log.report(key, text)

    def assemble(self, index: int, stamp_ns: int, members: dict[str, object]
                 ) -> tuple[MultiViewFrame, PeopleFrame | None]:
        views: dict[str, ViewFrame] = {}
        for name, st in self.streams.items():
            if not any(t in members for t in st.synced) and not self.people_in_topic:
                continue
            camera = self.calibration.camera(name, stamp_ns)
            if camera is None:
                self._problem(f"{name}: uncalibrated", f"camera {name}: skipped: {self.calibration.missing_reason(name)}")
                continue
            image = self._image(st, camera, members.get(st.image)) if st.image else None
            mask = self._mask(st, camera, members.get(st.mask)) if st.mask else None
            keypoints = (self._keypoints(st, camera, members[st.keypoints]) if st.keypoints and st.keypoints in members
                         else [])
            views[name] = ViewFrame(camera=camera, image=image, mask=mask, keypoints=keypoints)
        people = None
        if self.people_in_topic and self.people_in_topic in members:
            try:
                people = people_from_msg(members[self.people_in_topic], index, topic=self.people_in_topic)
            except RosMsgError as exc:
                self._problem(f"{self.people_in_topic}: bad", str(exc))
        return MultiViewFrame(index=index, stamp_ns=stamp_ns, views=views), people

    def _hri_keypoints(self, st: CameraStreams, camera: Camera, bodies):
        if bodies.missing:
            self._problem(f"{st.keypoints}: bodies missing", f"topic {st.keypoints}: no Skeleton2D came for "
                          f"tracked bodies {', '.join(bodies.missing)}; that view goes on without them")
        return self.hri.keypoints(st.camera, bodies, camera.width, camera.height)

    def _keypoints(self, st: CameraStreams, camera: Camera, msg) -> list:
        topic = st.keypoints
        try:
            people = (self._hri_keypoints(st, camera, msg) if self.hri is not None
                      else keypoints_from_msg(msg, topic=topic))
        except RosMsgError as exc:
            self._problem(f"{topic}: bad", f"{exc}; that view's keypoints are skipped")
            return []
        if not people:
            return []
        skeleton, joints = people[0].skeleton, people[0].num_joints
        if skeleton not in self._joints:
            self._problem(f"{topic}: skeleton", f"topic {topic}: skeleton {skeleton!r} is not one the init stage "
                          f"uses ({', '.join(sorted(self._joints))}); that view's keypoints are skipped")
            return []
        if self.skeleton is not None and skeleton != self.skeleton:
            self._problem(f"{topic}: skeleton", f"topic {topic}: skeleton {skeleton!r} in a {self.skeleton} stream; "
                          "that view's keypoints are skipped")
            return []
        if wrong := [p for p in people if p.num_joints != self._joints[skeleton]]:
            self._problem(f"{topic}: joints", f"topic {topic}: {len(wrong)} {skeleton} detection(s) with "
                          f"{wrong[0].num_joints} joints instead of {self._joints[skeleton]}; those are skipped")
            people = [p for p in people if p.num_joints == self._joints[skeleton]]
        if self.hri is None and nonfinite_joints(msg):
            self._problem(f"{topic}: non-finite", f"topic {topic}: inf coordinates or non-finite/negative scores; "
                          "those joints are treated as missing")
        if len(people) > self.max_people:
            self._problem(f"{topic}: too many people", f"topic {topic}: {len(people)} detections in one image; the "
                          f"{self.max_people} highest scoring are kept (max_people)")
            order = sorted(range(len(people)), key=lambda i: -float(people[i].scores.sum()))
            people = [people[i] for i in sorted(order[: self.max_people])]
        if people:
            self.skeleton = skeleton
        return people

    def _image(self, st: CameraStreams, camera: Camera, msg):
        if msg is None:
            return None
        if not self._declared_size_fits(st.image, st.camera, camera, msg, "image"):
            return None
        try:
            rgb = compressed_to_rgb(msg, topic=st.image) if hasattr(msg, "format") else image_to_rgb(msg, topic=st.image)
        except RosMsgError as exc:
            self._problem(f"{st.image}: decode", f"{exc}; camera {st.camera} goes on without images")
            return None
        return self._sized(st.image, st.camera, camera, rgb, "image")

    def _mask(self, st: CameraStreams, camera: Camera, msg):
        if msg is None:
            return None
        if not self._declared_size_fits(st.mask, st.camera, camera, msg, "mask"):
            return None
        try:
            mask = image_to_mask(msg, topic=st.mask)
        except RosMsgError as exc:
            self._problem(f"{st.mask}: decode", f"{exc}; camera {st.camera} goes on without masks")
            return None
        return self._sized(st.mask, st.camera, camera, mask, "mask")

    def _declared_size_fits(self, topic: str, name: str, camera: Camera, msg, what: str) -> bool:
        """Whether the size an image message declares is its camera's (read from the header, so a bad or
        huge declared size is refused before anything is decoded or allocated)."""
        try:
            width, height = compressed_size(msg, topic=topic) if hasattr(msg, "format") else image_size(msg, topic=topic)
        except RosMsgError as exc:
            self._problem(f"{topic}: decode", f"{exc}; camera {name} goes on without {what}s")
            return False
        if (width, height) != (camera.width, camera.height):
            self._problem(f"{topic}: size", f"topic {topic}: {what} is {width}x{height} but the camera_info of "
                          f"{name} says {camera.width}x{camera.height}; that {what} is not used")
            return False
        return True

    def _sized(self, topic: str, name: str, camera: Camera, pixels, what: str):
        if pixels.shape[:2] != (camera.height, camera.width):
            self._problem(f"{topic}: size", f"topic {topic}: {what} is {pixels.shape[1]}x{pixels.shape[0]} but the "
                          f"camera_info of {name} says {camera.width}x{camera.height}; that {what} is not used")
            return None
        try:
            ViewFrame(camera=camera, image=pixels if what == "image" else None, mask=pixels if what == "mask" else None)
        except CaptureError as exc:
            self._problem(f"{topic}: invalid", f"topic {topic}: {exc}")
            return None
        return pixels
