"""The one error class of the capture package."""


class CaptureError(ValueError):
    """A frame, view or keypoint set is malformed; the message names the camera (and frame) at fault."""
