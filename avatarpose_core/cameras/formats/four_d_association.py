"""4D Association (Zhang et al., CVPR 2020) calibration.json.

Format: an object camera id -> {"K": 9 numbers row-major, "RT": 12 numbers row-major 3x4 world -> camera
in metres, "imgSize": [width, height]}. No distortion.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from avatarpose_core.cameras.camera import Camera
from avatarpose_core.cameras.errors import CalibrationError
from avatarpose_core.cameras.formats._common import as_array, get_field, image_size, load_json, make_camera


def read_4da_calibration(path: str | Path) -> dict[str, Camera]:
    """Read a 4D Association calibration.json into cameras named by their ids ("0", "1", ...)."""
    path = Path(path)
    data = load_json(path)
    if not isinstance(data, dict) or not data:
        raise CalibrationError(f"{path}: expected a non-empty object camera id -> calibration")
    cameras = {}
    for name, entry in data.items():
        K = as_array(get_field(entry, "K", path, name), 9, path, name, "K").reshape(3, 3)
        RT = as_array(get_field(entry, "RT", path, name), 12, path, name, "RT").reshape(3, 4)
        width, height = image_size(get_field(entry, "imgSize", path, name), path, name, "imgSize")
        cameras[name] = make_camera(path, name=name, K=K, dist=np.zeros(5), R=RT[:, :3], t=RT[:, 3],
                                    width=width, height=height)
    return cameras
