"""Input from a stranger is data, never code: every file reader of the core, given a malformed file (empty,
truncated, of the wrong type, garbage bytes, NaN values), raises its own error class naming the file,
never a traceback from deep inside numpy, cv2, yaml or rosbags. Readers that salvage (a truncated bag)
instead read what is intact and say in `damage` which file was damaged."""
from __future__ import annotations

import json
import pickle
import shutil
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from avatarpose_core.shared_data import SharedDataError, read_arrays
from avatarpose_core.body import BodyModelError, load_body_model
from avatarpose_core.body.model_file import OPEN_MODEL_PATH, read_model_arrays, read_regressor_file
from avatarpose_core.cameras import (CalibrationError, read_4da_calibration, read_opencv_calibration,
                                     read_panoptic_calibration, read_voxelpose_calibration, write_opencv_calibration)
from avatarpose_core.init.errors import InitError
from avatarpose_core.init.openpose import read_detections
from avatarpose_core.rosmsg import BagReader, BagWriter, RosMsgError, get_typestore
from avatarpose_core.rosmsg.capture_bag import read_capture_bag
from avatarpose_core.rosmsg.typestore import MESSAGE_NAMES, find_msg_dir, read_msg_types
from avatarpose_core.synth.bvh import BVHError, read_bvh

FOUR_DA = {"0": {"K": [1000, 0, 320, 0, 1000, 240, 0, 0, 1], "RT": [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 2],
                 "imgSize": [640, 480]}}
VOXELPOSE = {"0": {"R": np.eye(3).tolist(), "T": [[100.0], [0.0], [-2000.0]], "fx": 500.0, "fy": 500.0,
                   "cx": 50.0, "cy": 40.0, "k": [[0.1], [0.0], [0.0]], "p": [[0.0], [0.0]]}}
PANOPTIC = {"cameras": [{"name": "00_01", "type": "hd", "resolution": [1920, 1080], "K": np.eye(3).tolist(),
                         "distCoef": [0, 0, 0, 0, 0], "R": np.eye(3).tolist(), "t": [[0], [0], [300]]}]}
BVH = """HIERARCHY
ROOT hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
  JOINT knee
  {
    OFFSET 0 -2 0
    CHANNELS 3 Xrotation Yrotation Zrotation
    End Site
    {
      OFFSET 0 -3 0
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.5
0 10 0 0 0 0 0 0 0
1 10 0 90 0 0 90 0 0
"""
#: A BODY_25 detection file of one frame with one candidate of joint 0 (no limbs then have candidates).
DETECTIONS = "4 1\n1\n0.5\n0.25\n0.9\n" + "0\n" * 24


def _json(data, path: Path) -> Path:
    path.write_text(json.dumps(data))
    return path


def _opencv_pair(folder: Path) -> tuple[Path, Path]:
    cameras = read_4da_calibration(_json(FOUR_DA, folder / "c.json"))
    write_opencv_calibration(cameras, folder / "intri.yml", folder / "extri.yml")
    return folder / "intri.yml", folder / "extri.yml"


def _model_arrays() -> dict:
    with np.load(OPEN_MODEL_PATH, allow_pickle=False) as npz:
        return {k: npz[k] for k in npz.files}


def _save_npz(path: Path, arrays: dict) -> Path:
    with path.open("wb") as fh:
        np.savez(fh, **arrays)
    return path


def _with_nan(arrays: dict, key: str) -> dict:
    out = dict(arrays)
    out[key] = out[key].astype(np.float64).copy()
    out[key].flat[0] = np.nan
    return out


def _tiny_bag(path: Path, *, k0: float = 500.0) -> Path:
    """A capture bag of one camera: its camera_info (with K[0] = k0) and its pose on /tf_static."""
    from avatarpose_core.cameras import Camera
    from avatarpose_core.rosmsg import camera_to_camera_info, cameras_to_tf_static

    store = get_typestore()
    camera = Camera(name="cam0", K=np.array([[500.0, 0, 32], [0, 500.0, 24], [0, 0, 1]]), dist=np.zeros(5),
                    R=np.eye(3), t=np.array([0.0, 0.0, 2.0]), width=64, height=48)
    info = camera_to_camera_info(camera, 10**9, typestore=store)
    info.k[0] = k0
    with BagWriter(path, typestore=store) as bag:
        bag.write("/tf_static", 0, cameras_to_tf_static([camera], typestore=store))
        bag.write("/cam0/camera_info", 10**9, info)
    return path


@dataclass
class Reader:
    """One file reader: how to write a valid file, read it, and which class its errors are."""

    error: type[Exception]
    write: Callable[[Path], Path]                     # writes a valid file into a folder, returns it
    read: Callable[[Path], object]                    # reads that file (the malformed copy)
    wrong_type: Callable[[Path], None]                # overwrites it with well-formed data of the wrong shape
    nan: Callable[[Path], None] | None                # overwrites it with NaN where a number belongs
    salvages: tuple[str, ...] = ()                    # corruptions it reads through, naming the damage
    cannot_tell: tuple[str, ...] = ()                 # corruptions that leave a valid file of the format


@dataclass
class BagRead:
    damage: str | None
    messages: list


def _read_bag(path: Path) -> BagRead:
    with BagReader(path) as bag:
        return BagRead(bag.damage, list(bag.messages()))


def _msg_dir(folder: Path) -> Path:
    shutil.copytree(find_msg_dir(), folder / "msg")
    return folder / "msg" / f"{MESSAGE_NAMES[0]}.msg"


READERS: dict[str, Reader] = {
    "4da calibration": Reader(
        CalibrationError, lambda d: _json(FOUR_DA, d / "calibration.json"), read_4da_calibration,
        lambda p: _json([1, 2, 3], p), lambda p: _json({"0": {**FOUR_DA["0"], "K": [float("nan")] * 9}}, p)),
    "voxelpose calibration": Reader(
        CalibrationError, lambda d: _json(VOXELPOSE, d / "calibration_shelf.json"),
        lambda p: read_voxelpose_calibration(p, (100, 80)), lambda p: _json({"0": [1, 2]}, p),
        lambda p: _json({"0": {**VOXELPOSE["0"], "fx": float("nan")}}, p)),
    "panoptic calibration": Reader(
        CalibrationError, lambda d: _json(PANOPTIC, d / "calibration_171204.json"), read_panoptic_calibration,
        lambda p: _json({"cameras": "00_01"}, p),
        lambda p: _json({"cameras": [{**PANOPTIC["cameras"][0], "t": [[float("nan")], [0], [1]]}]}, p)),
    "opencv intri.yml": Reader(
        CalibrationError, lambda d: _opencv_pair(d)[0], lambda p: read_opencv_calibration(p, p.with_name("extri.yml")),
        lambda p: p.write_text('%YAML:1.0\n---\nnames: "0"\nK_0: [1, 2]\n'),
        lambda p: p.write_text(p.read_text().replace("[ 1000., 0., 320.", "[ .nan, 0., 320."))),
    "opencv extri.yml": Reader(
        CalibrationError, lambda d: _opencv_pair(d)[1], lambda p: read_opencv_calibration(p.with_name("intri.yml"), p),
        lambda p: p.write_text('%YAML:1.0\n---\nnames:\n   - "0"\nRot_0: "identity"\nT_0: 3\n'),
        lambda p: p.write_text(p.read_text().replace("[ 0., 0., 2. ]", "[ 0., .nan, 2. ]"))),
    "body model .npz": Reader(
        BodyModelError, lambda d: Path(shutil.copy(OPEN_MODEL_PATH, d / "model.npz")), load_body_model,
        lambda p: _save_npz(p, {**_model_arrays(), "v_template": np.array(["a", "b", "c"])}),
        lambda p: _save_npz(p, _with_nan(_model_arrays(), "v_template"))),
    "body model .pkl": Reader(
        BodyModelError, lambda d: _pickle(d / "model.pkl", _model_arrays()), read_model_arrays,
        lambda p: _pickle(p, [1, 2, 3]), lambda p: _pickle(p, _with_nan(_model_arrays(), "posedirs"))),
    "keypoint regressors .npz": Reader(
        BodyModelError, lambda d: _save_npz(d / "regressors.npz", {"regressor_body25": np.full((25, 10), 0.1)}),
        lambda p: read_regressor_file(p, 10),
        lambda p: _save_npz(p, {"regressor_body25": np.full((25, 10), "x")}),
        lambda p: _save_npz(p, {"regressor_body25": np.full((25, 10), np.nan)})),
    "rosbag2 MCAP": Reader(
        RosMsgError, lambda d: next(_tiny_bag(d / "bag").glob("*.mcap")), _read_bag,
        lambda p: _json({"topics": []}, p), None, salvages=("truncated",)),
    "rosbag2 sqlite3": Reader(
        RosMsgError, lambda d: next(_sqlite_bag(d / "bag").glob("*.db3")), _read_bag,
        lambda p: _json({"topics": []}, p), None),
    "rosbag2 metadata.yaml": Reader(
        RosMsgError, lambda d: _tiny_bag(d / "bag") / "metadata.yaml", lambda p: _read_bag(p.parent),
        lambda p: p.write_text("rosbag2_bagfile_information: [1, 2]\n"),
        lambda p: p.write_text(p.read_text().replace("message_count: 1", "message_count: .nan", 1)),
        salvages=("empty", "truncated", "wrong type", "garbage bytes", "NaN values")),
    "capture bag": Reader(
        RosMsgError, lambda d: next(_tiny_bag(d / "bag").glob("*.mcap")), lambda p: read_capture_bag(p.parent),
        lambda p: _json({"topics": []}, p),
        lambda p: (shutil.rmtree(p.parent), _tiny_bag(p.parent, k0=float("nan"))), salvages=("truncated",)),
    "message definitions": Reader(  # a .msg has no end marker: one cut between fields is a shorter valid one
        RosMsgError, _msg_dir, lambda p: read_msg_types(p.parent),
        lambda p: p.write_text('{"fields": ["x"]}\n'), lambda p: p.write_text("float64 X=nan\nfloat64 x\n"),
        cannot_tell=("truncated",)),
    "openpose detections": Reader(
        InitError, lambda d: _text(d / "0.txt", DETECTIONS), lambda p: read_detections(p, 640, 480),
        lambda p: _json({"frames": []}, p), lambda p: p.write_text(DETECTIONS.replace("0.25", "nan"))),
    "benchmark arrays .npz": Reader(
        SharedDataError, lambda d: _save_npz(d / "shelf_gt_frames300_600_mm.npz", {"gt": np.zeros((4, 3, 14, 3)),
                                                                                  "frames": np.arange(3)}),
        lambda p: read_arrays(p, ("gt", "frames"), finite=("frames",)),
        lambda p: _save_npz(p, {"gt": np.zeros(3), "frames": np.array(["300", "301"])}),
        lambda p: _save_npz(p, {"gt": np.zeros(3), "frames": np.array([300.0, np.nan])})),
    "bvh motion": Reader(
        BVHError, lambda d: _text(d / "18_01.bvh", BVH), read_bvh, lambda p: _json({"HIERARCHY": []}, p),
        lambda p: p.write_text(BVH.replace("1 10 0 90", "1 nan 0 90"))),
}


def _pickle(path: Path, data) -> Path:
    path.write_bytes(pickle.dumps(data, protocol=2))
    return path


def _text(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def _sqlite_bag(path: Path) -> Path:
    store = get_typestore()
    with BagWriter(path, storage="sqlite3", typestore=store) as bag:
        bag.write("/groundtruth/people", 1, store.types["avatarpose_msgs/msg/SMPLPersonArray"](
            header=store.types["std_msgs/msg/Header"](
                stamp=store.types["builtin_interfaces/msg/Time"](sec=0, nanosec=1), frame_id="world"), people=[]))
    return path


def _truncate(path: Path) -> None:
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])


CORRUPTIONS: dict[str, Callable[[Reader, Path], None]] = {
    "empty": lambda reader, p: p.write_bytes(b""),
    "truncated": lambda reader, p: _truncate(p),
    "wrong type": lambda reader, p: reader.wrong_type(p),
    "garbage bytes": lambda reader, p: p.write_bytes(np.random.default_rng(7).integers(0, 256, 3000, np.uint8).tobytes()),
    "NaN values": lambda reader, p: reader.nan(p),
}
CASES = [pytest.param(name, corruption, id=f"{name}: {corruption}") for name, reader in READERS.items()
         for corruption in CORRUPTIONS
         if (corruption != "NaN values" or reader.nan is not None) and corruption not in reader.cannot_tell]


@pytest.mark.parametrize("name", READERS)
def test_the_valid_file_of_each_reader_reads(tmp_path, name):
    """The cases below start from a file the reader accepts, so each failure is the corruption's."""
    reader = READERS[name]
    result = reader.read(reader.write(tmp_path))
    if hasattr(result, "damage"):
        assert result.damage is None


@pytest.mark.parametrize("name,corruption", CASES)
def test_a_malformed_file_gives_the_readers_own_error_naming_the_file(tmp_path, name, corruption):
    reader = READERS[name]
    path = reader.write(tmp_path)
    CORRUPTIONS[corruption](reader, path)
    try:
        result = reader.read(path)
    except reader.error as exc:
        assert path.name in str(exc) or f"{path.parent}" in str(exc), exc
        return
    assert corruption in reader.salvages, f"{path.name} read without an error: {result!r:.300}"
    damage = result.damage  # a salvaging reader says which file was damaged
    assert damage and (path.name in damage or f"{path.parent}" in damage), damage
