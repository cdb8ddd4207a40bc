"""Write a SynthCapture as a folder of plain files and/or as a rosbag2 (MCAP) bag.

Folder layout:
    images/camN/000000.png      RGB
    masks/camN/000000.png       union mask 0/255
    calibration/intri.yml, extri.yml   OpenCV (cameras' writer)
    keypoints.json              per frame, per camera, the detected people (NaN -> null; gt_person is the
                                ground-truth index of each, for evaluation only)
    ground_truth.npz            SMPL parameters, 24 SMPL joints and detector-skeleton keypoints, (T, P, ...)
    ground_truth.json           the same SMPL parameters and joints, readable
    evaluation.npz              per-person instance (T, C, H, W) int8 and depth (T, C, H, W) float32 maps
    scene.json                  the SceneConfig, motion name, camera names, skeleton, stamps

Bag topics (docs/architecture.md): /camN/image_raw (rgb8), /camN/mask (mono8), /camN/camera_info,
/camN/keypoints, /tf_static, /groundtruth/people; every message through avatarpose_core.rosmsg.

Both are written under a temporary sibling and renamed into place at the end, so a failure leaves
nothing at the target path. Output bytes are a function of the capture only (fixed zip dates, no
wall-clock anywhere), so the same seed gives the same files.
"""
from __future__ import annotations

import dataclasses
import io
import json
import shutil
import tempfile
import zipfile
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np

from avatarpose_core.cameras import write_opencv_calibration
from avatarpose_core.synth.errors import SynthError
from avatarpose_core.synth.scene import SynthCapture

#: Zip entry date of the .npz files (the earliest a zip can store), for reproducible bytes.
ZIP_DATE = (1980, 1, 1, 0, 0, 0)


def _atomic(target: Path, write: Callable[[Path], None]) -> Path:
    """Run `write(tmp_target)` in a temporary sibling folder, then move the result to `target`."""
    target = Path(target)
    if target.exists():
        raise SynthError(f"{target} exists already; not overwriting it")
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp_dir = Path(tempfile.mkdtemp(prefix=f".{target.name}.partial-", dir=target.parent))
    try:
        staged = tmp_dir / target.name
        write(staged)
        staged.rename(target)
    finally:
        shutil.rmtree(tmp_dir, ignore_errors=True)
    return target


def _write_npz(path: Path, arrays: dict[str, np.ndarray]) -> None:
    """np.savez_compressed with fixed entry dates (numpy stamps the current time)."""
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for name, array in arrays.items():
            buffer = io.BytesIO()
            np.lib.format.write_array(buffer, np.ascontiguousarray(array), allow_pickle=False)
            info = zipfile.ZipInfo(f"{name}.npy", date_time=ZIP_DATE)
            info.compress_type = zipfile.ZIP_DEFLATED
            zf.writestr(info, buffer.getvalue())


def _png(path: Path, image: np.ndarray) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    pixels = cv2.cvtColor(image, cv2.COLOR_RGB2BGR) if image.ndim == 3 else image
    ok, data = cv2.imencode(".png", pixels)
    if not ok:
        raise SynthError(f"{path}: PNG encoding failed")
    path.write_bytes(data.tobytes())


def _nan_to_none(values: np.ndarray) -> list:
    return [None if not np.isfinite(v) else round(float(v), 4) for v in np.asarray(values).reshape(-1)]


def ground_truth_arrays(capture: SynthCapture) -> dict[str, np.ndarray]:
    """(T, P, ...) arrays of the ground truth: betas, global_orient, body_pose, transl, joints (24 SMPL),
    keypoints (detector skeleton), stamp_ns (T,)."""
    people = [[p for p in frame.people] for frame in capture.ground_truth]
    def stack(attr: str) -> np.ndarray:
        return np.array([[getattr(p, attr) for p in frame] for frame in people], dtype=np.float64)
    return {"betas": stack("betas"), "global_orient": stack("global_orient"), "body_pose": stack("body_pose"),
            "transl": stack("transl"), "joints": stack("joints"),
            "keypoints": np.stack(capture.gt_keypoints).astype(np.float64),
            "stamp_ns": np.array([f.stamp_ns for f in capture.frames], dtype=np.int64)}


def _scene_info(capture: SynthCapture) -> dict:
    config = dataclasses.asdict(capture.config)
    if not isinstance(capture.config.detector_noise, str):
        config["detector_noise"] = dataclasses.asdict(capture.config.detector_noise)
    return {"config": config, "motion": capture.motion_name, "cameras": list(capture.cameras),
            "skeleton": capture.skeleton, "frames": len(capture.frames),
            "stamps_ns": [f.stamp_ns for f in capture.frames]}


def write_folder(capture: SynthCapture, out_dir: str | Path) -> Path:
    """Write the capture as a folder (layout in the module docstring); returns the folder."""
    def write(root: Path) -> None:
        root.mkdir()
        for frame in capture.frames:
            for name, view in frame.views.items():
                _png(root / "images" / name / f"{frame.index:06d}.png", view.image)
                _png(root / "masks" / name / f"{frame.index:06d}.png", view.mask)
        (root / "calibration").mkdir()
        write_opencv_calibration(capture.cameras, root / "calibration" / "intri.yml",
                                 root / "calibration" / "extri.yml")
        keypoints = {"skeleton": capture.skeleton, "frames": [
            {"index": f.index, "stamp_ns": f.stamp_ns, "views": {
                name: [{"person_id": kp.person_id, "points": _nan_to_none(kp.points), "scores": _nan_to_none(kp.scores),
                        "gt_person": owner}
                       for kp, owner in zip(view.keypoints, capture.detection_owner[f.index][name])]
                for name, view in f.views.items()}}
            for f in capture.frames]}
        (root / "keypoints.json").write_text(json.dumps(keypoints) + "\n")
        arrays = ground_truth_arrays(capture)
        _write_npz(root / "ground_truth.npz", arrays)
        gt = {"body_model": capture.ground_truth[0].people[0].body_model if capture.ground_truth[0].people else "",
              "joint_set": "smpl24", "frames": [
                  {"index": f.index, "stamp_ns": f.stamp_ns, "people": [
                      {"track_id": p.track_id, "betas": _nan_to_none(p.betas), "global_orient": _nan_to_none(p.global_orient),
                       "body_pose": _nan_to_none(p.body_pose), "transl": _nan_to_none(p.transl),
                       "joints": _nan_to_none(p.joints)} for p in f.people]}
                  for f in capture.ground_truth]}
        (root / "ground_truth.json").write_text(json.dumps(gt) + "\n")
        names = list(capture.cameras)
        _write_npz(root / "evaluation.npz", {
            "instance": np.array([[inst[n] for n in names] for inst in capture.instance], dtype=np.int8),
            "depth": np.array([[d[n] for n in names] for d in capture.depth], dtype=np.float32),
            "cameras": np.array(names)})
        (root / "scene.json").write_text(json.dumps(_scene_info(capture), indent=2) + "\n")

    return _atomic(Path(out_dir), write)


def write_bag(capture: SynthCapture, bag_path: str | Path, *, storage: str = "mcap") -> Path:
    """Write the capture as a rosbag2 bag (topics in the module docstring); returns the bag folder."""
    from avatarpose_core.rosmsg.capture_bag import write_capture_bag

    def write(path: Path) -> None:
        write_capture_bag(path, capture.cameras, capture.frames, skeleton=capture.skeleton,
                          ground_truth=capture.ground_truth, storage=storage)

    return _atomic(Path(bag_path), write)
