"""The 4D Association detection format (as released with its Shelf/Campus data):

    FOLDER/calibration.json     camera id -> K, RT, imgSize (`read_4da_calibration`)
    FOLDER/detection/<id>.txt   OpenPose BODY_25 bottom-up candidates with part affinities, all frames

Each view's candidates are grouped into people with OpenPose's greedy PAF assembly
(`avatarpose_core.init.openpose`, the reader the Shelf benchmark uses), giving BODY_25 keypoints.
"""
from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

from avatarpose_core.cameras import CalibrationError, read_4da_calibration
from avatarpose_core.capture import MultiViewFrame, ViewFrame
from avatarpose_core.init.errors import InitError
from avatarpose_core.init.openpose import assemble_people, read_detections

from .capture import ImportedCapture, ros_camera_names, stamp_of
from .errors import ImporterError

SKELETON = "body25"


def is_4da_folder(folder: Path) -> bool:
    return (folder / "calibration.json").is_file() and (folder / "detection").is_dir()


def read_4da(folder: str | Path, *, fps: float = 30.0, max_frames: int | None = None) -> ImportedCapture:
    """Read a 4D Association folder (every detection file is parsed here; people are assembled per frame).

    Raises:
        ImporterError: a missing or malformed calibration or detection file, a detection file for a camera
            not in calibration.json, or frame counts that differ between cameras; names the file.
    """
    folder = Path(folder)
    calib = folder / "calibration.json"
    try:
        cameras = read_4da_calibration(calib)
    except CalibrationError as exc:
        raise ImporterError(str(exc)) from None
    det_dir = folder / "detection"
    stray = sorted(p.name for p in det_dir.glob("*.txt") if p.stem not in cameras)
    if stray:
        raise ImporterError(f"{det_dir / stray[0]}: camera {Path(stray[0]).stem!r} is not in {calib} "
                            f"(cameras there: {', '.join(cameras)})")
    detections = {}
    for name, cam in cameras.items():
        path = det_dir / f"{name}.txt"
        if not path.is_file():
            raise ImporterError(f"{path}: missing: camera {name!r} of {calib} has no detection file")
        try:
            detections[name] = read_detections(path, cam.width, cam.height)
        except InitError as exc:
            raise ImporterError(str(exc)) from None
    counts = {n: len(d) for n, d in detections.items()}
    if len(set(counts.values())) > 1:
        listing = ", ".join(f"{det_dir / n}.txt: {c}" for n, c in counts.items())
        raise ImporterError(f"frame count mismatch between cameras ({listing})")
    n = next(iter(counts.values()))
    n = n if max_frames is None else min(n, max_frames)
    renamed = ros_camera_names(list(cameras), str(calib))
    bag_cameras = {renamed[c]: cam.replace(name=renamed[c]) for c, cam in cameras.items()}

    def frames() -> Iterator[MultiViewFrame]:
        for i in range(n):
            views = {renamed[c]: ViewFrame(bag_cameras[renamed[c]], None, None, assemble_people(detections[c][i]))
                     for c in cameras}
            yield MultiViewFrame(i, stamp_of(i, fps), views)

    return ImportedCapture(bag_cameras, n, SKELETON, False, False, frames,
                           {c: r for c, r in renamed.items() if c != r}, f"4D Association folder {folder}")
