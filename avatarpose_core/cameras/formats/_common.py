"""Shared checks for calibration readers: every failure names the file, the camera and the field."""
from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from avatarpose_core.cameras.camera import Camera
from avatarpose_core.cameras.errors import CalibrationError


def load_json(path: str | Path) -> Any:
    """Parse a JSON file; missing or invalid files raise CalibrationError naming the file."""
    path = Path(path)
    try:
        with path.open("r", encoding="utf-8") as f:
            return json.load(f)
    except FileNotFoundError:
        raise CalibrationError(f"{path}: calibration file not found") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise CalibrationError(f"{path}: not valid JSON ({exc})") from None


def get_field(entry: Any, key: str, path: Path, camera: str) -> Any:
    if not isinstance(entry, dict):
        raise CalibrationError(f"{path}: camera {camera!r}: expected an object, got {type(entry).__name__}")
    if key not in entry:
        raise CalibrationError(f"{path}: camera {camera!r}: missing field {key!r}")
    return entry[key]


def as_array(value: Any, size: int, path: Path, camera: str, key: str) -> np.ndarray:
    """A finite float64 vector of exactly `size` numbers (nested lists are flattened row-major)."""
    try:
        a = np.asarray(value, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise CalibrationError(f"{path}: camera {camera!r}: field {key!r} is not a numeric array") from None
    if a.size != size:
        raise CalibrationError(f"{path}: camera {camera!r}: field {key!r} must have {size} numbers, got {a.size}")
    if not np.isfinite(a).all():
        raise CalibrationError(f"{path}: camera {camera!r}: field {key!r} has non-finite values")
    return a


def as_number(value: Any, path: Path, camera: str, key: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise CalibrationError(f"{path}: camera {camera!r}: field {key!r} must be a finite number, got {value!r}")
    return float(value)


def image_size(value: Any, path: Path, camera: str, key: str) -> tuple[int, int]:
    """(width, height) from a 2-element list of positive integers."""
    if (not isinstance(value, (list, tuple)) or len(value) != 2
            or not all(isinstance(v, (int, np.integer)) and not isinstance(v, bool) and v > 0 for v in value)):
        raise CalibrationError(f"{path}: camera {camera!r}: field {key!r} must be [width, height] positive "
                               f"integers, got {value!r}")
    return int(value[0]), int(value[1])


def make_camera(path: Path, **fields: Any) -> Camera:
    """Construct a Camera, prefixing any validation error with the file name."""
    try:
        return Camera(**fields)
    except CalibrationError as exc:
        raise CalibrationError(f"{path}: {exc}") from None
