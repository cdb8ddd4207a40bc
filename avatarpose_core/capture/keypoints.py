"""2D keypoints of one person in one view, as every stage consumes them."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from avatarpose_core.capture.errors import CaptureError


@dataclass(eq=False)
class PersonKeypoints2D:
    """One person's 2D keypoints in one image.

    Attributes:
        points: (J, 2) float32 pixel coordinates (OpenCV convention: pixel centres at integers).
        scores: (J,) float32 detection confidences, >= 0.
        skeleton: joint set name (see `avatarpose_core.body.joint_sets`), e.g. "body25", "coco17".
        person_id: identity/track id if known, -1 otherwise.
    A joint is missing when either coordinate is NaN or its score is 0 (or NaN).
    """

    points: np.ndarray
    scores: np.ndarray
    skeleton: str
    person_id: int = -1

    def __post_init__(self) -> None:
        try:
            points = np.asarray(self.points, dtype=np.float32)
            scores = np.asarray(self.scores, dtype=np.float32)
        except (TypeError, ValueError) as exc:
            raise CaptureError(f"keypoints of person {self.person_id}: not numeric ({exc})") from None
        who = f"keypoints of person {self.person_id} ({self.skeleton!r})"
        if points.ndim != 2 or points.shape[1] != 2:
            raise CaptureError(f"{who}: points must have shape (J, 2), got {points.shape}")
        if scores.shape != (points.shape[0],):
            raise CaptureError(f"{who}: scores must have shape ({points.shape[0]},), got {scores.shape}")
        if np.isinf(points).any():
            raise CaptureError(f"{who}: points contain inf (use NaN for missing joints)")
        if np.isinf(scores).any() or (scores < 0).any():
            raise CaptureError(f"{who}: scores must be finite and >= 0 (NaN means missing)")
        if not isinstance(self.skeleton, str) or not self.skeleton:
            raise CaptureError(f"{who}: skeleton must be a non-empty joint set name")
        if isinstance(self.person_id, bool) or not isinstance(self.person_id, (int, np.integer)):
            raise CaptureError(f"{who}: person_id must be an int, got {self.person_id!r}")
        self.points, self.scores, self.person_id = points, scores, int(self.person_id)

    @property
    def num_joints(self) -> int:
        return int(self.points.shape[0])

    @property
    def valid(self) -> np.ndarray:
        """(J,) bool: joints that are present (finite coordinates and score > 0)."""
        return np.isfinite(self.points).all(axis=1) & (self.scores > 0)

    def as_array(self) -> np.ndarray:
        """(J, 3) float32 rows (x, y, score); missing joints get score 0 (coordinates kept as stored)."""
        return np.concatenate([self.points, np.where(self.valid, self.scores, 0.0)[:, None]], axis=1)

    @classmethod
    def from_array(cls, array: np.ndarray, skeleton: str, person_id: int = -1) -> PersonKeypoints2D:
        """Build from a (J, 3) array of rows (x, y, score)."""
        a = np.asarray(array, dtype=np.float32)
        if a.ndim != 2 or a.shape[1] != 3:
            raise CaptureError(f"keypoints of person {person_id}: array must have shape (J, 3), got {a.shape}")
        return cls(points=a[:, :2], scores=a[:, 2], skeleton=skeleton, person_id=person_id)
