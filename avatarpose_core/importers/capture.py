"""What every importer produces: a recording's cameras and a stream of multi-view frames.

Frames are produced lazily (images and masks are read as the bag is written), so a long recording never
sits in memory. Camera names become ROS namespaces in the bag (`/<cam>/keypoints`): a name that is not a
valid ROS name token (e.g. "0", "01", "cam-1") is prefixed with "cam" and its other characters replaced by
"_" (`ros_camera_names`); the importer reports the renaming.
"""
from __future__ import annotations

import re
from collections.abc import Callable, Iterator
from dataclasses import dataclass

from avatarpose_core.cameras import Camera
from avatarpose_core.capture import MultiViewFrame

from .errors import ImporterError

_ROS_TOKEN = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")


@dataclass
class ImportedCapture:
    """A recording read from a folder.

    Attributes:
        cameras: bag camera name -> Camera (named as in the bag).
        num_frames: frames every camera has.
        skeleton: joint set of the keypoints ("body25").
        has_images, has_masks: whether every view of every frame carries an image / a mask.
        frames: a callable returning an iterator of the MultiViewFrames in time order (index 0..num_frames-1).
        renamed: original camera name -> bag name, for the names that had to change.
        source: what was read, for the report ("EasyMocap folder X", ...).
    """

    cameras: dict[str, Camera]
    num_frames: int
    skeleton: str
    has_images: bool
    has_masks: bool
    frames: Callable[[], Iterator[MultiViewFrame]]
    renamed: dict[str, str]
    source: str


def ros_camera_names(names: list[str], where: str) -> dict[str, str]:
    """Original camera name -> a valid ROS namespace token ("0" -> "cam0"), distinct for distinct names.

    Raises:
        ImporterError: two names map to the same token; names `where` (the calibration file).
    """
    out: dict[str, str] = {}
    for name in names:
        token = name if _ROS_TOKEN.match(name) else "cam" + re.sub(r"[^A-Za-z0-9_]", "_", name)
        if token in out.values():
            clash = next(k for k, v in out.items() if v == token)
            raise ImporterError(f"{where}: cameras {clash!r} and {name!r} both become ROS namespace {token!r}")
        out[name] = token
    return out


def stamp_of(index: int, fps: float, start_ns: int = 0) -> int:
    """Stamp (int ns) of frame `index` at `fps` frames per second."""
    return start_ns + round(index * 1e9 / fps)
