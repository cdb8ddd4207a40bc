"""VoxelPose / Faster VoxelPose calibration JSON (Shelf, Campus, Panoptic-derived and custom sequences).

Per camera: "R" (3x3), "T" (3x1) in millimetres, "fx", "fy", "cx", "cy", "k" [k1, k2, k3], "p" [p1, p2].
VoxelPose projects with `x_cam = R @ (X - T)` (its cameras.py `project_point_radial`), so T is the
camera centre in world millimetres, and its distortion is OpenCV's with p1 = p[0], p2 = p[1]. We return
`R`, `t = -R @ T / 1000`. The file stores no image size, so the caller gives it.

Two layouts exist: an object camera id -> camera (Shelf, Campus), and Faster VoxelPose's demo
`{"<sequence>": [camera, ...]}` (cameras named by list position). The Faster VoxelPose demo holds the
calibration of the original 1920x1080 Panoptic frames; its 960x512 JPEGs are letterboxed copies.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from avatarpose_core.cameras.camera import Camera
from avatarpose_core.cameras.errors import CalibrationError
from avatarpose_core.cameras.formats._common import as_array, as_number, get_field, load_json, make_camera

MM_PER_M = 1000.0


def _camera(entry: Any, name: str, path: Path, size: tuple[int, int]) -> Camera:
    R = as_array(get_field(entry, "R", path, name), 9, path, name, "R").reshape(3, 3)
    T = as_array(get_field(entry, "T", path, name), 3, path, name, "T")
    fx, fy, cx, cy = (as_number(get_field(entry, k, path, name), path, name, k) for k in ("fx", "fy", "cx", "cy"))
    k = as_array(get_field(entry, "k", path, name), 3, path, name, "k")
    p = as_array(get_field(entry, "p", path, name), 2, path, name, "p")
    K = np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])
    dist = np.array([k[0], k[1], p[0], p[1], k[2]])
    return make_camera(path, name=name, K=K, dist=dist, R=R, t=-R @ T / MM_PER_M, width=size[0], height=size[1])


def read_voxelpose_calibration(path: str | Path, image_size: tuple[int, int]) -> dict[str, Camera]:
    """Read a VoxelPose-style calibration JSON.

    Args:
        path: the JSON file.
        image_size: (width, height) of the images the calibration belongs to (Shelf 1032x776,
            Campus 360x288, Panoptic HD 1920x1080); the format does not store it.
    Returns:
        Cameras by id ("0", "1", ...), in metres.
    Raises:
        CalibrationError: naming the file, camera and field at fault.
    """
    path = Path(path)
    width, height = image_size
    data = load_json(path)
    if not isinstance(data, dict) or not data:
        raise CalibrationError(f"{path}: expected a non-empty JSON object")
    if len(data) == 1 and isinstance(next(iter(data.values())), list):  # Faster VoxelPose sequence layout
        entries = {str(i): entry for i, entry in enumerate(next(iter(data.values())))}
        if not entries:
            raise CalibrationError(f"{path}: sequence {next(iter(data))!r} lists no cameras")
    else:
        entries = data
    return {name: _camera(entry, name, path, (width, height)) for name, entry in entries.items()}
