"""Calibrated cameras (numpy geometry, torch ops) and readers/writers of calibration formats."""
from avatarpose_core.cameras.camera import Camera
from avatarpose_core.cameras.errors import CalibrationError

__all__ = ["Camera", "CalibrationError"]
