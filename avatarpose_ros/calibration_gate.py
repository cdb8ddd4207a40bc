"""Frames whose cameras are not calibrated yet: held back from the stages, counted, warned and reported.

Calibration comes from CameraInfo and /tf_static, which may arrive late or never (a /tf_static published
volatile never reaches a late subscriber). A frame with no calibrated camera cannot be initialised, so it
is dropped here, before windowing, instead of reaching the initialiser with zero cameras; a frame with
some calibrated cameras goes on with those. Which cameras lack calibration, and since which frame, is
kept for the warnings and /diagnostics.
"""
from __future__ import annotations

import logging
from dataclasses import dataclass

from .inputs import Calibration

log = logging.getLogger(__name__)


@dataclass
class CalibrationWait:
    """Work item: say in /diagnostics that frames are dropped while `cameras` lack calibration."""

    stamp_ns: int
    text: str
    cameras: list[str]


class CalibrationGate:
    """Admit a frame if one of its cameras is calibrated at its stamp.

    Args:
        calibration: the cameras known so far.
        report_every: warn (and report) on the first dropped frame, then once every `report_every`.
    """

    def __init__(self, calibration: Calibration, report_every: int):
        self.calibration = calibration
        self.report_every = max(1, report_every)
        self.since: dict[str, int] = {}   # camera -> stamp of the first frame it lacked calibration in
        self.dropped = 0

    def admit(self, stamp: int, cameras: list[str]) -> tuple[bool, CalibrationWait | None]:
        """(whether the frame stamped `stamp` over `cameras` goes on, a report to publish if one is due)."""
        missing = [c for c in cameras if self.calibration.camera(c, stamp) is None]
        for camera in missing:
            self.since.setdefault(camera, stamp)
        for camera in [c for c in cameras if c in self.since and c not in missing]:
            log.warning("camera %s: calibrated from the frame stamped %d ns on (had none since %d ns)", camera,
                        stamp, self.since.pop(camera))
        if len(missing) < len(cameras):
            return True, None
        self.dropped += 1
        if self.dropped != 1 and self.dropped % self.report_every:
            return False, None
        text = self.describe(missing)
        log.warning("frame stamped %d ns dropped: none of its cameras is calibrated yet (%s); waiting for "
                    "calibration, %d frames dropped so far", stamp, text, self.dropped)
        return False, CalibrationWait(stamp, text, missing)

    def describe(self, cameras: list[str]) -> str:
        """Why `cameras` lack calibration and since when, cameras with the same reason and start together."""
        groups: dict[tuple[str, int], list[str]] = {}
        for camera in cameras:
            if camera in self.since:
                groups.setdefault((self.calibration.missing_reason(camera), self.since[camera]), []).append(camera)
        return "; ".join(f"{', '.join(names)}: {reason}, since the frame stamped {since} ns"
                         for (reason, since), names in groups.items())
