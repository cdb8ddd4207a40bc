"""CMU Panoptic Studio calibration JSON (calibration_<sequence>.json, camera_parameters.json).

Format: {"cameras": [{"name": "00_03", "type": "hd"|"vga"|"kinect-color"|..., "resolution": [w, h],
"K": 3x3, "distCoef": [k1, k2, p1, p2, k3], "R": 3x3, "t": 3x1 in centimetres}, ...]}, with
`x_cam = R @ X + t`. Panoptic's world has Y pointing down (the floor is near y = 0, people at
negative y); `PANOPTIC_TO_Z_UP` maps it to our Z-up world (the same axes VoxelPose uses).
"""
from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

import numpy as np

from avatarpose_core.cameras.camera import Camera
from avatarpose_core.cameras.errors import CalibrationError
from avatarpose_core.cameras.formats._common import as_array, get_field, image_size, load_json, make_camera

CM_PER_M = 100.0
#: Rigid map Panoptic world -> Z-up world: (x, y, z) -> (x, z, -y).
PANOPTIC_TO_Z_UP = np.array([[1.0, 0, 0, 0], [0, 0, 1.0, 0], [0, -1.0, 0, 0], [0, 0, 0, 1.0]])


def read_panoptic_calibration(path: str | Path, camera_types: Iterable[str] | None = ("hd",),
                              z_up: bool = False) -> dict[str, Camera]:
    """Read a Panoptic calibration into cameras named as in the file ("00_03"), in metres.

    Args:
        path: the JSON file.
        camera_types: keep only these `type`s ("hd", "vga", "kinect-color", ...); None keeps all.
        z_up: express the cameras in our Z-up world (`PANOPTIC_TO_Z_UP`) instead of Panoptic's Y-down.
    Raises:
        CalibrationError: naming the file, camera and field at fault.
    """
    path = Path(path)
    data = load_json(path)
    entries = data.get("cameras") if isinstance(data, dict) else None
    if not isinstance(entries, list):
        raise CalibrationError(f"{path}: expected an object with a 'cameras' list")
    keep = None if camera_types is None else set(camera_types)
    cameras: dict[str, Camera] = {}
    for i, entry in enumerate(entries):
        name = get_field(entry, "name", path, f"#{i}")
        if not isinstance(name, str) or not name:
            raise CalibrationError(f"{path}: camera #{i}: field 'name' must be a non-empty string")
        kind = get_field(entry, "type", path, name)
        if keep is not None and kind not in keep:
            continue
        if name in cameras:
            raise CalibrationError(f"{path}: camera {name!r} appears twice")
        K = as_array(get_field(entry, "K", path, name), 9, path, name, "K").reshape(3, 3)
        dist = as_array(get_field(entry, "distCoef", path, name), 5, path, name, "distCoef")
        R = as_array(get_field(entry, "R", path, name), 9, path, name, "R").reshape(3, 3)
        t = as_array(get_field(entry, "t", path, name), 3, path, name, "t") / CM_PER_M
        width, height = image_size(get_field(entry, "resolution", path, name), path, name, "resolution")
        cam = make_camera(path, name=name, K=K, dist=dist, R=R, t=t, width=width, height=height)
        cameras[name] = cam.world_transformed(PANOPTIC_TO_Z_UP) if z_up else cam
    if not cameras:
        raise CalibrationError(f"{path}: no cameras of type {sorted(keep or [])}")
    return cameras
