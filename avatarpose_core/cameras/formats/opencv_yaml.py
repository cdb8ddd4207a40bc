"""OpenCV FileStorage calibration as used by EasyMocap: intri.yml + extri.yml.

intri.yml: `names` (a sequence of camera names), `K_<name>` (3x3), `dist_<name>` (1x5, or 1x4 without
k3), optionally `H_<name>`, `W_<name>` (image size). extri.yml: `Rot_<name>` (3x3, preferred) and/or
`R_<name>` (3x1 Rodrigues vector), `T_<name>` (3x1, metres), with `x_cam = R @ X + T`.
"""
from __future__ import annotations

import os
from pathlib import Path

import cv2
import numpy as np

from avatarpose_core.cameras.camera import Camera
from avatarpose_core.cameras.errors import CalibrationError
from avatarpose_core.cameras.formats._common import make_camera


def _open(path: Path) -> cv2.FileStorage:
    if not path.is_file():
        raise CalibrationError(f"{path}: calibration file not found")
    try:
        fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    except (cv2.error, SystemError) as exc:  # cv2 wraps parse errors in SystemError
        cause = exc.__cause__ if isinstance(exc, SystemError) and exc.__cause__ is not None else exc
        detail = str(cause).strip().split(" error: ")[-1]
        raise CalibrationError(f"{path}: not a readable OpenCV FileStorage file ({detail})") from None
    if not fs.isOpened():
        raise CalibrationError(f"{path}: not a readable OpenCV FileStorage file")
    return fs


def _names(fs: cv2.FileStorage, path: Path) -> list[str]:
    node = fs.getNode("names")
    if node.empty() or not node.isSeq():
        raise CalibrationError(f"{path}: missing 'names' sequence of camera names")
    names = []
    for i in range(node.size()):
        item = node.at(i)
        names.append(item.string() if item.isString() else str(int(item.real())))
    if len(set(names)) != len(names):
        raise CalibrationError(f"{path}: 'names' lists a camera twice: {names}")
    return names


def _matrix(fs: cv2.FileStorage, key: str, sizes: tuple[int, ...], path: Path, name: str,
            required: bool = True) -> np.ndarray | None:
    node = fs.getNode(key)
    if node.empty():
        if required:
            raise CalibrationError(f"{path}: camera {name!r}: missing field {key!r}")
        return None
    try:
        m = node.mat()
    except cv2.error:  # a scalar, string or map where a matrix belongs: cv2 asserts deep inside
        m = None
    if m is None:
        raise CalibrationError(f"{path}: camera {name!r}: field {key!r} is not an opencv-matrix")
    m = np.asarray(m, dtype=np.float64).reshape(-1)
    if m.size not in sizes:
        raise CalibrationError(f"{path}: camera {name!r}: field {key!r} must have {' or '.join(map(str, sizes))} "
                               f"numbers, got {m.size}")
    if not np.isfinite(m).all():
        raise CalibrationError(f"{path}: camera {name!r}: field {key!r} has non-finite values")
    return m


def _int(fs: cv2.FileStorage, key: str, path: Path, name: str) -> int | None:
    node = fs.getNode(key)
    if node.empty():
        return None
    value = node.real()
    if not node.isInt() or value <= 0:
        raise CalibrationError(f"{path}: camera {name!r}: field {key!r} must be a positive integer")
    return int(value)


def read_opencv_calibration(intri_yml: str | Path, extri_yml: str | Path,
                            image_size: tuple[int, int] | None = None) -> dict[str, Camera]:
    """Read EasyMocap-style intri.yml/extri.yml into cameras named as in intri.yml's `names`.

    Args:
        image_size: (width, height) for cameras whose H_/W_ entries are absent.
    Raises:
        CalibrationError: naming the file, camera and field at fault.
    """
    intri_path, extri_path = Path(intri_yml), Path(extri_yml)
    intri, extri = _open(intri_path), _open(extri_path)
    try:
        cameras = {}
        for name in _names(intri, intri_path):
            K = _matrix(intri, f"K_{name}", (9,), intri_path, name).reshape(3, 3)
            dist = _matrix(intri, f"dist_{name}", (4, 5), intri_path, name, required=False)
            dist = np.zeros(5) if dist is None else np.pad(dist, (0, 5 - dist.size))
            width, height = _int(intri, f"W_{name}", intri_path, name), _int(intri, f"H_{name}", intri_path, name)
            if width is None or height is None:
                if image_size is None:
                    raise CalibrationError(f"{intri_path}: camera {name!r}: no W_{name}/H_{name} image size "
                                           f"and no image_size given")
                width, height = image_size
            R = _matrix(extri, f"Rot_{name}", (9,), extri_path, name, required=False)
            if R is None:
                rvec = _matrix(extri, f"R_{name}", (3, 9), extri_path, name, required=False)
                if rvec is None:
                    raise CalibrationError(f"{extri_path}: camera {name!r}: neither Rot_{name} nor R_{name} given")
                R = cv2.Rodrigues(rvec)[0] if rvec.size == 3 else rvec
            R = R.reshape(3, 3)
            t = _matrix(extri, f"T_{name}", (3,), extri_path, name)
            cameras[name] = make_camera(extri_path, name=name, K=K, dist=dist, R=R, t=t, width=width, height=height)
        return cameras
    finally:
        intri.release()
        extri.release()


def write_opencv_calibration(cameras: dict[str, Camera], intri_yml: str | Path, extri_yml: str | Path) -> None:
    """Write cameras as EasyMocap-style intri.yml/extri.yml (with W_/H_ sizes, R_ and Rot_).

    Both files are written to temporary names first and renamed only when complete, so a failure never
    leaves a half-written calibration behind.
    """
    if not cameras:
        raise CalibrationError(f"{intri_yml}: no cameras to write")
    paths = [Path(intri_yml), Path(extri_yml)]
    temps = [p.with_name(f".{p.stem}.{os.getpid()}.tmp{p.suffix or '.yml'}") for p in paths]
    try:
        intri = cv2.FileStorage(str(temps[0]), cv2.FILE_STORAGE_WRITE)
        extri = cv2.FileStorage(str(temps[1]), cv2.FILE_STORAGE_WRITE)
        for fs in (intri, extri):
            fs.startWriteStruct("names", cv2.FileNode_SEQ)
            for name in cameras:
                fs.write("", str(name))
            fs.endWriteStruct()
        for name, cam in cameras.items():
            if name != cam.name:
                raise CalibrationError(f"{intri_yml}: key {name!r} holds camera {cam.name!r}")
            intri.write(f"K_{name}", cam.K)
            intri.write(f"dist_{name}", cam.dist[None])
            intri.write(f"H_{name}", int(cam.height))
            intri.write(f"W_{name}", int(cam.width))
            extri.write(f"R_{name}", cv2.Rodrigues(cam.R)[0])
            extri.write(f"Rot_{name}", cam.R)
            extri.write(f"T_{name}", cam.t[:, None])
        intri.release()
        extri.release()
        for temp, path in zip(temps, paths):
            os.replace(temp, path)
    finally:
        for temp in temps:
            temp.unlink(missing_ok=True)
