"""Multi-view folders as AvatarPose and EasyMocap users hold them.

    FOLDER/intri.yml, extri.yml          OpenCV calibration (EasyMocap's; also accepted under calibration/)
    FOLDER/openpose/<cam>/*_keypoints.json   OpenPose JSON per frame     } one of the two
    FOLDER/annots/<cam>/*.json               EasyMocap annots per frame  }
    FOLDER/images/<cam>/*.jpg|png        optional (the init stage needs none); or videos/<cam>.mp4|avi|mov
    FOLDER/mask/<cam>/*.png              optional union masks (also masks/, mask_gt/ as AvatarPose's Hi4D
                                         preparation writes, mask-schp/; or any folder named by `masks`):
                                         a pixel is a person where any channel is set (colour labels too)

Cameras are intri.yml's `names`. A camera's files are taken in sorted name order, frame i being the i-th
file of every folder, so OpenPose's own names (`<video>_000000000012_keypoints.json`) need no renaming;
every camera (and its images and masks) must have the same number of frames.
"""
from __future__ import annotations

import logging
from collections.abc import Iterator
from pathlib import Path

import cv2
import numpy as np

from avatarpose_core.cameras import CalibrationError, read_opencv_calibration
from avatarpose_core.capture import CaptureError, MultiViewFrame, ViewFrame

from .capture import ImportedCapture, ros_camera_names, stamp_of
from .errors import ImporterError
from .openpose_json import SKELETON, read_easymocap_annots, read_openpose_json

log = logging.getLogger(__name__)
IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png", ".bmp")
VIDEO_SUFFIXES = (".mp4", ".avi", ".mov", ".mkv")
MASK_FOLDERS = ("mask", "masks", "mask_gt", "mask-schp")


def calibration_files(folder: Path) -> tuple[Path, Path] | None:
    """(intri.yml, extri.yml) of an EasyMocap folder, or None when it has none."""
    for where in (folder, folder / "calibration"):
        if (where / "intri.yml").is_file() and (where / "extri.yml").is_file():
            return where / "intri.yml", where / "extri.yml"
    return None


def _files(folder: Path, suffixes: tuple[str, ...], ending: str = "") -> list[Path]:
    return sorted(p for p in folder.iterdir() if p.is_file() and p.name.lower().endswith(suffixes) and
                  p.name.endswith(ending))


def _keypoint_files(folder: Path, names: list[str], intri: Path):
    """(kind, camera -> files) from openpose/ or annots/; every camera present and no stray folder."""
    for kind, sub, suffix, ending in (("openpose", "openpose", (".json",), "_keypoints.json"),
                                      ("annots", "annots", (".json",), "")):
        root = folder / sub
        if not root.is_dir():
            continue
        stray = sorted(p.name for p in root.iterdir() if p.is_dir() and p.name not in names)
        if stray:
            raise ImporterError(f"{root / stray[0]}: camera {stray[0]!r} has keypoints but is not in {intri} "
                                f"(cameras there: {', '.join(names)})")
        files = {}
        for name in names:
            if not (root / name).is_dir():
                raise ImporterError(f"{root / name}: missing: camera {name!r} of {intri} has no keypoints folder")
            files[name] = _files(root / name, suffix, ending)
            if not files[name]:
                raise ImporterError(f"{root / name}: no {ending or '.json'} keypoint files")
        return kind, files
    raise ImporterError(f"{folder}: no keypoints: expected openpose/<cam>/*_keypoints.json or annots/<cam>/*.json")


def _same_count(counts: dict[str, int], what: str) -> int:
    if len(set(counts.values())) > 1:
        listing = ", ".join(f"{k}: {v}" for k, v in counts.items())
        raise ImporterError(f"frame count mismatch between cameras in {what} ({listing})")
    return next(iter(counts.values()))


def read_easymocap(folder: str | Path, *, fps: float = 30.0, max_frames: int | None = None,
                   masks: str | None = None) -> ImportedCapture:
    """Scan an EasyMocap/AvatarPose folder (layout in the module docstring); frames are read when iterated.

    `masks` names the mask folder (relative to `folder`); default the first of MASK_FOLDERS present.

    Raises:
        ImporterError: a missing or malformed calibration, keypoint, image, video or mask file, a camera
            missing from extri.yml, or frame counts that differ between cameras; names the file or folder.
    """
    folder = Path(folder)
    calib = calibration_files(folder)
    if calib is None:
        raise ImporterError(f"{folder}: no intri.yml and extri.yml (EasyMocap calibration) in it or in calibration/")
    intri, extri = calib
    image_dir = folder / "images"
    video_dir = folder / "videos"
    try:
        cameras = read_opencv_calibration(intri, extri)
    except CalibrationError as exc:
        if "image size" not in str(exc):
            raise ImporterError(str(exc)) from None
        cameras = None  # sizes from the images below
    names = list(cameras) if cameras is not None else _names_only(intri)
    kind, keypoints = _keypoint_files(folder, names, intri)
    where = f"{folder / kind}/<cam>"
    n = _same_count({f"{kind}/{c}": len(f) for c, f in keypoints.items()}, where)
    images: dict[str, list[Path]] | None = None
    videos: dict[str, Path] | None = None
    if image_dir.is_dir():
        images = {c: _files(image_dir / c, IMAGE_SUFFIXES) if (image_dir / c).is_dir() else [] for c in names}
        if not any(images.values()) and video_dir.is_dir():
            images = None  # an empty images/ beside videos/: the videos are the images
    if images is not None:
        for c, files in images.items():
            if len(files) != n:
                raise ImporterError(f"{image_dir / c}: {len(files)} images but {len(keypoints[c])} keypoint files in "
                                    f"{folder / kind / c} (frame count mismatch)")
    elif video_dir.is_dir():
        videos = {}
        for c in names:
            found = [p for p in video_dir.glob(f"{c}.*") if p.suffix.lower() in VIDEO_SUFFIXES]
            if not found:
                raise ImporterError(f"{video_dir}: no video for camera {c!r} ({c}.mp4 or another of {VIDEO_SUFFIXES})")
            videos[c] = found[0]
            count = _video_frames(found[0])
            if count != n:
                raise ImporterError(f"{found[0]}: {count} frames but {n} keypoint files per camera (frame count mismatch)")
    mask_name = masks
    masks: dict[str, list[Path]] | None = None
    if mask_name is not None and not (folder / mask_name).is_dir():
        raise ImporterError(f"{folder / mask_name}: no such mask folder")
    mask_root = (folder / mask_name if mask_name is not None else
                 next((folder / m for m in MASK_FOLDERS if (folder / m).is_dir()), None))
    if mask_root is not None:
        masks = {c: _files(mask_root / c, IMAGE_SUFFIXES) if (mask_root / c).is_dir() else [] for c in names}
        for c, files in masks.items():
            if len(files) != n:
                raise ImporterError(f"{mask_root / c}: {len(files)} masks but {n} keypoint files per camera "
                                    f"(frame count mismatch)")
    if cameras is None:
        try:
            cameras = read_opencv_calibration(intri, extri, image_size=_first_size(images, videos, intri))
        except CalibrationError as exc:
            raise ImporterError(str(exc)) from None
    n = n if max_frames is None else min(n, max_frames)
    renamed_map = ros_camera_names(names, str(intri))
    bag_cameras = {renamed_map[c]: cam.replace(name=renamed_map[c]) for c, cam in cameras.items()}
    reader = read_openpose_json if kind == "openpose" else read_easymocap_annots

    def frames() -> Iterator[MultiViewFrame]:
        streams = {c: cv2.VideoCapture(str(p)) for c, p in (videos or {}).items()}
        try:
            for i in range(n):
                views = {}
                for c in names:
                    cam = bag_cameras[renamed_map[c]]
                    image = (_image(images[c][i], cam) if images is not None else
                             _video_frame(streams[c], videos[c], i, cam) if videos is not None else None)
                    mask = _mask(masks[c][i], cam) if masks is not None else None
                    try:
                        views[cam.name] = ViewFrame(cam, image, mask, reader(keypoints[c][i]))
                    except CaptureError as exc:
                        raise ImporterError(f"{keypoints[c][i]}: {exc}") from None
                yield MultiViewFrame(i, stamp_of(i, fps), views)
        finally:
            for s in streams.values():
                s.release()

    return ImportedCapture(bag_cameras, n, SKELETON, images is not None or videos is not None, masks is not None,
                           frames, {c: r for c, r in renamed_map.items() if c != r},
                           f"EasyMocap folder {folder} ({kind} keypoints)")


def _names_only(intri: Path) -> list[str]:
    fs = cv2.FileStorage(str(intri), cv2.FILE_STORAGE_READ)
    try:
        node = fs.getNode("names")
        return [node.at(i).string() for i in range(node.size())]
    finally:
        fs.release()


def _first_size(images, videos, intri: Path) -> tuple[int, int]:
    if images:
        first = next(iter(images.values()))[0]
        pixels = cv2.imread(str(first), cv2.IMREAD_UNCHANGED)
        if pixels is None:
            raise ImporterError(f"{first}: cannot read image")
        return int(pixels.shape[1]), int(pixels.shape[0])
    if videos:
        path = next(iter(videos.values()))
        cap = cv2.VideoCapture(str(path))
        try:
            w, h = int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)), int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT))
        finally:
            cap.release()
        if w > 0 and h > 0:
            return w, h
        raise ImporterError(f"{path}: cannot read the video's frame size")
    raise ImporterError(f"{intri}: no W_<cam>/H_<cam> image sizes, and no images or videos to take them from")


def _video_frames(path: Path) -> int:
    cap = cv2.VideoCapture(str(path))
    try:
        if not cap.isOpened():
            raise ImporterError(f"{path}: cannot open video")
        return int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
    finally:
        cap.release()


def _sized(pixels: np.ndarray, cam, path: Path, what: str) -> np.ndarray:
    if pixels.shape[:2] != (cam.height, cam.width):
        raise ImporterError(f"{path}: {what} is {pixels.shape[1]}x{pixels.shape[0]} but the calibration of camera "
                            f"{cam.name} says {cam.width}x{cam.height}")
    return pixels


def _image(path: Path, cam) -> np.ndarray:
    bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if bgr is None:
        raise ImporterError(f"{path}: cannot read image")
    return _sized(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), cam, path, "image")


def _video_frame(stream, path: Path, index: int, cam) -> np.ndarray:
    ok, bgr = stream.read()
    if not ok:
        raise ImporterError(f"{path}: video ends at frame {index}")
    return _sized(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), cam, path, f"frame {index}")


def _mask(path: Path, cam) -> np.ndarray:
    pixels = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if pixels is None:
        raise ImporterError(f"{path}: cannot read mask")
    level = pixels.max(axis=2) if pixels.ndim == 3 else pixels    # colour label masks: any channel
    peak = int(level.max())
    threshold = 0 if peak < 32 else peak // 2   # label ids (0/1, 0/1/2 ...) vs 0/255 (JPEG-noisy) or 16-bit masks
    return _sized(np.where(level > threshold, 255, 0).astype(np.uint8), cam, path, "mask")
