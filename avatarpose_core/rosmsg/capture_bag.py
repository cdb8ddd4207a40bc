"""Capture bags: multi-view frames written as a rosbag2 bag, and read back, with the rosmsg conversions alone.

`write_capture_bag` is the one writer of the layout (the synthetic captures and `refiner import` use it);
`read_capture_bag` reads it back. The bag layout of docs/architecture.md: `/camN/image_raw` (rgb8), `/camN/mask` (mono8), `/camN/camera_info`,
`/camN/keypoints`, `/tf_static`, `/groundtruth/people`. This is the plain reader the replay test and
`avatarpose_ros.tools.bench` compare the refiner's bag transport against, so it shares no code with it.
"""
from __future__ import annotations

from collections.abc import Iterable, Mapping
from itertools import chain
from pathlib import Path
from typing import NamedTuple

from rosbags.typesys.store import Typestore

from avatarpose_core.cameras import Camera
from avatarpose_core.capture import CaptureError, MultiViewFrame, ViewFrame
from avatarpose_core.people import PeopleError, PeopleFrame

from .bag import BagReader, BagWriter
from .cameras import camera_to_camera_info, cameras_from_ros, cameras_to_tf_static, optical_frame
from .errors import BagError, RosMsgError
from .images import image_to_mask, image_to_rgb, mask_to_image, rgb_to_image
from .keypoints import keypoints_from_msg, keypoints_to_msg
from .people import people_from_msg, people_to_msg
from .typestore import PERSON_KEYPOINTS_2D_ARRAY, get_typestore

GROUND_TRUTH_TOPIC = "/groundtruth/people"


def write_capture_bag(path: str | Path, cameras: Mapping[str, Camera], frames: Iterable[MultiViewFrame], *,
                      skeleton: str, images: bool = True, masks: bool = True,
                      ground_truth: Iterable[PeopleFrame] | None = None, storage: str = "mcap",
                      typestore: Typestore | None = None) -> int:
    """Write frames (any iterable: a generator streams them) as a capture bag; returns the frames written.

    Per frame and view (in the frame's view order): `/<cam>/image_raw` (if `images`), `/<cam>/mask` (if
    `masks`), `/<cam>/camera_info`, `/<cam>/keypoints` (`skeleton`), then the frame's `/groundtruth/people`
    when `ground_truth` is given (one PeopleFrame per frame); `/tf_static` once, at the first frame's stamp.
    A view without an image or mask where they are declared is an error naming the frame and camera.

    Raises:
        BagError: the bag exists, a frame lacks a declared image or mask, or a message cannot be written.
    """
    store = typestore or get_typestore("humble")
    frames = iter(frames)
    first = next(frames, None)
    if first is None:
        raise BagError(f"bag {path}: no frames to write")
    truth = iter(ground_truth) if ground_truth is not None else None
    count = 0
    with BagWriter(path, storage=storage, typestore=store) as bag:
        bag.add_topic("/tf_static", "tf2_msgs/msg/TFMessage")
        for name in cameras:
            if images:
                bag.add_topic(f"/{name}/image_raw", "sensor_msgs/msg/Image")
            if masks:
                bag.add_topic(f"/{name}/mask", "sensor_msgs/msg/Image")
            bag.add_topic(f"/{name}/camera_info", "sensor_msgs/msg/CameraInfo")
            bag.add_topic(f"/{name}/keypoints", PERSON_KEYPOINTS_2D_ARRAY)
        if truth is not None:
            bag.add_topic(GROUND_TRUTH_TOPIC, "avatarpose_msgs/msg/SMPLPersonArray")
        bag.write("/tf_static", first.stamp_ns, cameras_to_tf_static(cameras, "world", first.stamp_ns, typestore=store))
        for frame in chain([first], frames):
            stamp = frame.stamp_ns
            for name, view in frame.views.items():
                cam, fid = view.camera, optical_frame(name)
                for wanted, pixels, what in ((images, view.image, "image"), (masks, view.mask, "mask")):
                    if wanted and pixels is None:
                        raise BagError(f"bag {path}: frame {frame.index} camera {name}: no {what}, but the bag "
                                       f"declares {what}s for every camera")
                if images:
                    bag.write(f"/{name}/image_raw", stamp, rgb_to_image(view.image, stamp, fid, typestore=store))
                if masks:
                    bag.write(f"/{name}/mask", stamp, mask_to_image(view.mask, stamp, fid, typestore=store))
                bag.write(f"/{name}/camera_info", stamp, camera_to_camera_info(cam, stamp, typestore=store))
                bag.write(f"/{name}/keypoints", stamp, keypoints_to_msg(
                    view.keypoints, stamp, fid, cam.width, cam.height, skeleton=skeleton, typestore=store))
            if truth is not None:
                people = next(truth, None)
                if people is None:
                    raise BagError(f"bag {path}: no ground truth for frame {frame.index}")
                bag.write(GROUND_TRUTH_TOPIC, stamp, people_to_msg(people, "world", typestore=store))
            count += 1
    return count


class CaptureBag(NamedTuple):
    cameras: dict[str, Camera]
    frames: list[MultiViewFrame]           # one per stamp, time-ordered, indices 0..N-1
    ground_truth: dict[int, PeopleFrame]   # stamp (ns) -> the bag's ground-truth people, where recorded
    damage: str | None = None              # what was damaged in the bag (BagReader.damage), None if sound


def read_capture_bag(path: str | Path) -> CaptureBag:
    """Every frame of a capture bag (images, masks, keypoints per camera) and its ground truth.

    Raises:
        BagError: the bag cannot be read, a camera stream has no camera_info, or a message is unusable
            (the text names the bag, then the topic or camera).
    """
    try:
        return _read(Path(path))
    except BagError:
        raise
    except (RosMsgError, CaptureError, PeopleError) as exc:  # a message that converts to nothing usable
        raise BagError(f"capture bag {path}: {exc}") from exc


def _read(path: Path) -> CaptureBag:
    by_stamp: dict[int, dict[str, dict]] = {}
    infos, tfs, truth = {}, [], {}
    with BagReader(path) as bag:
        for topic, _, stamp, msg in bag.messages():
            if topic == "/tf_static":
                tfs.append(msg)
            elif topic == GROUND_TRUTH_TOPIC:
                truth[stamp] = people_from_msg(msg, topic=topic)
            elif topic.count("/") >= 2:  # /<camera>/<stream>; other topics are not capture streams
                camera, kind = topic.strip("/").split("/", 1)
                if kind == "camera_info":
                    infos.setdefault(camera, msg)
                by_stamp.setdefault(stamp, {}).setdefault(camera, {})[kind] = msg
    if missing := sorted({c for views in by_stamp.values() for c in views} - set(infos)):
        raise BagError(f"{path}: no camera_info for {', '.join(missing)}")
    cameras = cameras_from_ros(infos, tfs)
    frames = []
    for index, stamp in enumerate(sorted(by_stamp)):
        views = {}
        for camera, msgs in sorted(by_stamp[stamp].items()):
            image = image_to_rgb(msgs["image_raw"], topic=f"/{camera}/image_raw") if "image_raw" in msgs else None
            mask = image_to_mask(msgs["mask"], topic=f"/{camera}/mask") if "mask" in msgs else None
            keypoints = keypoints_from_msg(msgs["keypoints"], topic=f"/{camera}/keypoints") if "keypoints" in msgs else []
            views[camera] = ViewFrame(cameras[camera], image, mask, keypoints)
        frames.append(MultiViewFrame(index, stamp, views))
    return CaptureBag(cameras, frames, truth, bag.damage)
