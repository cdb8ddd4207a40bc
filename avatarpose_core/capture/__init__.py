"""The capture types every stage consumes: per-view 2D keypoints, images and masks, synchronised frames."""
from avatarpose_core.capture.errors import CaptureError
from avatarpose_core.capture.frames import CaptureWindow, MultiViewFrame, ViewFrame
from avatarpose_core.capture.keypoints import PersonKeypoints2D

__all__ = ["CaptureError", "CaptureWindow", "MultiViewFrame", "PersonKeypoints2D", "ViewFrame"]
