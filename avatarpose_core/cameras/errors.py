"""The one error class of the cameras package."""


class CalibrationError(ValueError):
    """A calibration is malformed or inconsistent; the message names the file, camera and field."""
