"""Skeletons drawn over camera images: the refiner's overlay topic and the summary picture."""
from __future__ import annotations

import cv2
import numpy as np

from avatarpose_core.body.joint_sets import get_joint_set
from avatarpose_core.cameras import Camera
from avatarpose_core.people import PeopleFrame
from avatarpose_core.rosmsg.markers import track_colour


def draw_people(image: np.ndarray, camera: Camera, people: PeopleFrame, *, thickness: int | None = None) -> np.ndarray:
    """A copy of the RGB uint8 (H, W, 3) `image` with each person's bones and joints projected by `camera`,
    in the person's track colour (the same colours as the MarkerArray), and its track id at the head."""
    out = np.array(image, copy=True)
    size = thickness or max(1, round(min(out.shape[:2]) / 160))
    for person in people.people:
        joints = np.asarray(person.joints, np.float64)
        present = np.isfinite(joints).all(axis=1)
        if not present.any():
            continue
        uv = np.full((len(joints), 2), np.nan)
        visible = present.copy()
        visible[present] = camera.depth(joints[present]) > 1e-3
        if visible.any():
            uv[visible] = camera.project(joints[visible])
        colour = tuple(int(255 * c) for c in track_colour(person.track_id))
        for a, b in get_joint_set(person.joint_set).bones:
            if max(a, b) < len(uv) and visible[a] and visible[b]:
                cv2.line(out, _pt(uv[a]), _pt(uv[b]), colour, size, cv2.LINE_AA)
        for k in np.nonzero(visible)[0]:
            cv2.circle(out, _pt(uv[k]), size + 1, colour, -1, cv2.LINE_AA)
        top = uv[visible][np.argmin(uv[visible][:, 1])]
        cv2.putText(out, str(person.track_id), _pt(top - [0, 4 * size]), cv2.FONT_HERSHEY_SIMPLEX, 0.3 * size + 0.2,
                    colour, size, cv2.LINE_AA)
    return out


def _pt(uv: np.ndarray) -> tuple[int, int]:
    return int(round(float(np.clip(uv[0], -1e5, 1e5)))), int(round(float(np.clip(uv[1], -1e5, 1e5))))


def side_by_side(images: list[np.ndarray]) -> np.ndarray:
    """Images (H_i, W_i, 3) placed left to right, scaled to the tallest height."""
    height = max(im.shape[0] for im in images)
    scaled = [im if im.shape[0] == height else
              cv2.resize(im, (round(im.shape[1] * height / im.shape[0]), height)) for im in images]
    return np.concatenate(scaled, axis=1)
