"""A capture bag read back as multi-view frames, with the rosmsg conversions alone.

The bag layout of docs/architecture.md: `/camN/image_raw` (rgb8), `/camN/mask` (mono8), `/camN/camera_info`,
`/camN/keypoints`, `/tf_static`, `/groundtruth/people`. This is the plain reader the replay test and
`avatarpose_ros.tools.bench` compare the refiner's bag transport against, so it shares no code with it.
"""
from __future__ import annotations

from pathlib import Path
from typing import NamedTuple

from avatarpose_core.cameras import Camera
from avatarpose_core.capture import CaptureError, MultiViewFrame, ViewFrame
from avatarpose_core.people import PeopleError, PeopleFrame

from .bag import BagReader
from .cameras import cameras_from_ros
from .errors import BagError, RosMsgError
from .images import image_to_mask, image_to_rgb
from .keypoints import keypoints_from_msg
from .people import people_from_msg

GROUND_TRUTH_TOPIC = "/groundtruth/people"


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
