"""Synchronised multi-view frames: what the initialisation, avatar and refinement stages consume."""
from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field

import numpy as np

from avatarpose_core.cameras.camera import Camera
from avatarpose_core.capture.errors import CaptureError
from avatarpose_core.capture.keypoints import PersonKeypoints2D


def _check_image(image: np.ndarray, camera: Camera) -> np.ndarray:
    if not isinstance(image, np.ndarray) or image.dtype != np.uint8:
        raise CaptureError(f"camera {camera.name!r}: image must be a np.uint8 array, got "
                           f"{getattr(image, 'dtype', type(image))}")
    expected = (camera.height, camera.width, 3)
    if image.shape != expected:
        raise CaptureError(f"camera {camera.name!r}: image must have shape {expected} (H, W, 3 RGB), "
                           f"got {image.shape}")
    return image


def _check_mask(mask: np.ndarray, camera: Camera) -> np.ndarray:
    if not isinstance(mask, np.ndarray) or mask.dtype not in (np.uint8, np.bool_):
        raise CaptureError(f"camera {camera.name!r}: mask must be a np.uint8 (0/255) or bool array, got "
                           f"{getattr(mask, 'dtype', type(mask))}")
    expected = (camera.height, camera.width)
    if mask.shape != expected:
        raise CaptureError(f"camera {camera.name!r}: mask must have shape {expected}, got {mask.shape}")
    if mask.dtype == np.bool_:
        return mask.astype(np.uint8) * np.uint8(255)
    return mask


@dataclass(eq=False)
class ViewFrame:
    """One camera's data at one instant.

    Attributes:
        camera: the calibrated camera (its size fixes the image and mask shapes).
        image: (H, W, 3) uint8 RGB, or None.
        mask: (H, W) uint8 foreground mask 0/255 (a bool mask is converted), or None.
        keypoints: 2D keypoints of the people detected in this view (any order).
    """

    camera: Camera
    image: np.ndarray | None = None
    mask: np.ndarray | None = None
    keypoints: list[PersonKeypoints2D] = field(default_factory=list)

    def __post_init__(self) -> None:
        if not isinstance(self.camera, Camera):
            raise CaptureError(f"ViewFrame.camera must be a Camera, got {type(self.camera).__name__}")
        if self.image is not None:
            self.image = _check_image(self.image, self.camera)
        if self.mask is not None:
            self.mask = _check_mask(self.mask, self.camera)
        self.keypoints = list(self.keypoints)
        for kp in self.keypoints:
            if not isinstance(kp, PersonKeypoints2D):
                raise CaptureError(f"camera {self.camera.name!r}: keypoints must be PersonKeypoints2D, "
                                   f"got {type(kp).__name__}")

    @property
    def name(self) -> str:
        return self.camera.name

    @property
    def num_people(self) -> int:
        return len(self.keypoints)

    def keypoints_array(self, num_joints: int | None = None) -> np.ndarray:
        """(P, J, 3) float32 rows (x, y, score) of every person; missing joints have score 0.

        All people must share one skeleton. With no people the result is (0, num_joints or 0, 3).
        """
        if not self.keypoints:
            return np.zeros((0, num_joints or 0, 3), dtype=np.float32)
        skeletons = {kp.skeleton for kp in self.keypoints}
        sizes = {kp.num_joints for kp in self.keypoints}
        if len(skeletons) > 1 or len(sizes) > 1:
            raise CaptureError(f"camera {self.name!r}: people have different skeletons {sorted(skeletons)} "
                               f"or joint counts {sorted(sizes)}; cannot stack")
        if num_joints is not None and sizes != {num_joints}:
            raise CaptureError(f"camera {self.name!r}: expected {num_joints} joints, got {sizes.pop()}")
        return np.stack([kp.as_array() for kp in self.keypoints])


@dataclass(eq=False)
class MultiViewFrame:
    """All views at one instant. `views` is keyed by camera name (each key equals its camera's name)."""

    index: int
    stamp_ns: int
    views: dict[str, ViewFrame]

    def __post_init__(self) -> None:
        for label in ("index", "stamp_ns"):
            value = getattr(self, label)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
                raise CaptureError(f"frame {self.index!r}: {label} must be an int, got {value!r}")
            setattr(self, label, int(value))
        if not isinstance(self.views, dict):
            raise CaptureError(f"frame {self.index}: views must be a dict camera name -> ViewFrame")
        for key, view in self.views.items():
            if not isinstance(view, ViewFrame):
                raise CaptureError(f"frame {self.index}, camera {key!r}: expected a ViewFrame, "
                                   f"got {type(view).__name__}")
            if view.camera.name != key:
                raise CaptureError(f"frame {self.index}: view key {key!r} holds camera {view.camera.name!r}")

    @property
    def camera_names(self) -> list[str]:
        return list(self.views)

    @property
    def cameras(self) -> dict[str, Camera]:
        return {name: view.camera for name, view in self.views.items()}

    def num_people(self) -> dict[str, int]:
        """Number of detected people per view."""
        return {name: view.num_people for name, view in self.views.items()}

    def __getitem__(self, camera_name: str) -> ViewFrame:
        try:
            return self.views[camera_name]
        except KeyError:
            raise CaptureError(f"frame {self.index}: no view from camera {camera_name!r} "
                               f"(have {self.camera_names})") from None


@dataclass(eq=False)
class CaptureWindow:
    """A run of frames from one camera rig, in time order, with the rig's cameras.

    Every frame's views must come from `cameras` (a frame may lack some views); stamps must not decrease.
    """

    cameras: dict[str, Camera]
    frames: list[MultiViewFrame]

    def __post_init__(self) -> None:
        self.frames = list(self.frames)
        for name, cam in self.cameras.items():
            if not isinstance(cam, Camera) or cam.name != name:
                raise CaptureError(f"capture window: camera key {name!r} does not hold Camera {name!r}")
        last = None
        for frame in self.frames:
            for name, view in frame.views.items():
                if name not in self.cameras:
                    raise CaptureError(f"frame {frame.index}: camera {name!r} is not in the window's rig "
                                       f"{sorted(self.cameras)}")
                if view.camera != self.cameras[name]:
                    raise CaptureError(f"frame {frame.index}: camera {name!r} differs from the rig's calibration")
            if last is not None and frame.stamp_ns < last:
                raise CaptureError(f"frame {frame.index}: stamp {frame.stamp_ns} ns is earlier than the "
                                   f"previous frame's {last} ns")
            last = frame.stamp_ns

    @classmethod
    def from_frames(cls, frames: Sequence[MultiViewFrame]) -> CaptureWindow:
        """A window whose rig is the union of the frames' cameras."""
        cameras: dict[str, Camera] = {}
        for frame in frames:
            for name, cam in frame.cameras.items():
                cameras.setdefault(name, cam)
        return cls(cameras=cameras, frames=list(frames))

    @property
    def stamps_ns(self) -> np.ndarray:
        return np.array([f.stamp_ns for f in self.frames], dtype=np.int64)

    def __len__(self) -> int:
        return len(self.frames)

    def __iter__(self) -> Iterator[MultiViewFrame]:
        return iter(self.frames)

    def __getitem__(self, i: int) -> MultiViewFrame:
        return self.frames[i]
