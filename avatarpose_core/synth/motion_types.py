"""Motion handed to the renderer: SMPL parameters per person over time, at one frame rate.

Poses are axis-angle in the world frame of the contract (Z up, floor z = 0). Resampling interpolates
rotations on the sphere (quaternion slerp per joint), never axis-angle vectors linearly, and
translations linearly.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation


class MotionError(ValueError):
    """A motion that cannot be built or resampled as asked (the message says which and why)."""


@dataclass(frozen=True)
class PersonMotion:
    """One person's SMPL parameters over T frames.

    Attributes:
        betas: shape coefficients (10,), constant over time.
        global_orient: root rotation, axis-angle, canonical -> world (T, 3).
        body_pose: the 23 other joints' local rotations, axis-angle (T, 69).
        transl: world translation (T, 3), metres.
    """

    betas: np.ndarray
    global_orient: np.ndarray
    body_pose: np.ndarray
    transl: np.ndarray

    def __post_init__(self) -> None:
        T = np.shape(self.global_orient)[0] if np.ndim(self.global_orient) == 2 else -1
        expected = {"betas": (10,), "global_orient": (T, 3), "body_pose": (T, 69), "transl": (T, 3)}
        for name, shape in expected.items():
            value = np.asarray(getattr(self, name), dtype=np.float64)
            if value.shape != shape or T < 0:
                raise MotionError(f"PersonMotion.{name} must have shape {shape}, got {value.shape}")
            if not np.isfinite(value).all():
                raise MotionError(f"PersonMotion.{name} has non-finite values")
            object.__setattr__(self, name, value)

    @property
    def num_frames(self) -> int:
        return int(self.global_orient.shape[0])

    @property
    def poses(self) -> np.ndarray:
        """All 24 joint rotations, axis-angle (T, 24, 3): global_orient then body_pose."""
        return np.concatenate([self.global_orient[:, None], self.body_pose.reshape(-1, 23, 3)], axis=1)

    def frames(self, index: slice | np.ndarray) -> PersonMotion:
        """The same person restricted to some frames (a slice or an index array)."""
        return PersonMotion(self.betas, self.global_orient[index], self.body_pose[index], self.transl[index])

    def with_poses(self, poses: np.ndarray, transl: np.ndarray) -> PersonMotion:
        """A copy with new rotations (T, 24, 3) and translations (T, 3), same betas."""
        poses = np.asarray(poses, dtype=np.float64)
        return PersonMotion(self.betas, poses[:, 0], poses[:, 1:].reshape(len(poses), 69), transl)


@dataclass(frozen=True)
class Motion:
    """Several people moving together, frame-synchronous, at `fps` frames per second.

    Attributes:
        people: one PersonMotion per person, all with the same frame count.
        fps: frames per second.
        name: short name (e.g. "18_01+19_01" or "hug").
        source: where it came from (file paths, or "procedural").
        info: measured figures (retargeting error, interpenetration), for reports.
    """

    people: list[PersonMotion]
    fps: float
    name: str
    source: str
    info: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not self.people:
            raise MotionError(f"motion {self.name!r} has no people")
        counts = {p.num_frames for p in self.people}
        if len(counts) != 1:
            raise MotionError(f"motion {self.name!r}: people have different frame counts {sorted(counts)}")
        if not self.fps > 0:
            raise MotionError(f"motion {self.name!r}: fps must be positive, got {self.fps}")

    @property
    def num_frames(self) -> int:
        return self.people[0].num_frames

    @property
    def duration(self) -> float:
        """Seconds from the first to the last frame."""
        return (self.num_frames - 1) / self.fps

    def __getitem__(self, index: slice) -> Motion:
        """Frames `index` (a slice) of every person."""
        if not isinstance(index, slice):
            raise TypeError("Motion is sliced with a slice, e.g. motion[10:26]")
        people = [p.frames(index) for p in self.people]
        if people[0].num_frames == 0:
            raise MotionError(f"motion {self.name!r}: slice {index} selects no frames")
        step = index.step or 1
        return Motion(people, self.fps / abs(step), self.name, self.source, dict(self.info))

    def window(self, start: float, frames: int) -> Motion:
        """`frames` frames from time `start` seconds (MotionError if the motion is too short)."""
        first = int(round(start * self.fps))
        if first < 0 or first + frames > self.num_frames:
            raise MotionError(
                f"motion {self.name!r}: {frames} frames from {start:.3f} s do not fit in "
                f"{self.num_frames} frames at {self.fps:g} fps")
        return self[first:first + frames]

    def resample(self, fps: float) -> Motion:
        """The motion at another frame rate over the same time span (slerped rotations)."""
        if not fps > 0:
            raise MotionError(f"motion {self.name!r}: target fps must be positive, got {fps}")
        src_t = np.arange(self.num_frames) / self.fps
        count = int(np.floor(self.duration * fps + 1e-9)) + 1
        dst_t = np.arange(count) / fps
        people = [p.with_poses(slerp_rotvecs(p.poses, src_t, dst_t), lerp(p.transl, src_t, dst_t))
                  for p in self.people]
        return Motion(people, float(fps), self.name, self.source, dict(self.info))


def lerp(values: np.ndarray, src_t: np.ndarray, dst_t: np.ndarray) -> np.ndarray:
    """Linear interpolation of (T, ...) samples at times src_t (T,) to times dst_t (S,) -> (S, ...)."""
    i0, w = _brackets(src_t, dst_t)
    w = w.reshape((-1,) + (1,) * (values.ndim - 1))
    return values[i0] * (1.0 - w) + values[i0 + 1] * w


def slerp_rotvecs(rotvecs: np.ndarray, src_t: np.ndarray, dst_t: np.ndarray) -> np.ndarray:
    """Spherical interpolation of axis-angle tracks (T, K, 3) sampled at src_t (T,) to dst_t -> (S, K, 3)."""
    T, K, _ = rotvecs.shape
    quats = Rotation.from_rotvec(rotvecs.reshape(-1, 3)).as_quat().reshape(T, K, 4)
    i0, w = _brackets(src_t, dst_t)
    q0, q1 = quats[i0], quats[i0 + 1]
    dot = np.sum(q0 * q1, axis=-1, keepdims=True)
    q1 = np.where(dot < 0, -q1, q1)  # shortest arc
    dot = np.clip(np.abs(dot), 0.0, 1.0)
    theta = np.arccos(dot)
    sin = np.sin(theta)
    w = w[:, None, None]
    small = sin < 1e-8
    safe = np.where(small, 1.0, sin)
    a = np.where(small, 1.0 - w, np.sin((1.0 - w) * theta) / safe)
    b = np.where(small, w, np.sin(w * theta) / safe)
    q = a * q0 + b * q1
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    return Rotation.from_quat(q.reshape(-1, 4)).as_rotvec().reshape(len(dst_t), K, 3)


def _brackets(src_t: np.ndarray, dst_t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For each dst time: the index of the sample before it and the weight of the one after."""
    if len(src_t) == 1:
        raise MotionError("cannot interpolate a single frame")
    dst_t = np.clip(dst_t, src_t[0], src_t[-1])
    i0 = np.clip(np.searchsorted(src_t, dst_t, side="right") - 1, 0, len(src_t) - 2)
    w = (dst_t - src_t[i0]) / (src_t[i0 + 1] - src_t[i0])
    return i0, w
