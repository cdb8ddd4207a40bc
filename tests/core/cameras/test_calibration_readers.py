"""Calibration readers and writers: round trips and clear errors on malformed input."""
import json

import numpy as np
import pytest

from avatarpose_core.cameras import (
    CalibrationError, Camera, camera_from_intrinsics, read_4da_calibration, read_opencv_calibration,
    read_panoptic_calibration, read_voxelpose_calibration, write_opencv_calibration)


def write_json(path, data):
    path.write_text(json.dumps(data))
    return path


FOUR_DA = {"0": {"K": [1000, 0, 320, 0, 1000, 240, 0, 0, 1], "RT": [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 2],
                 "imgSize": [640, 480]}}


def test_4da_reader_small_file(tmp_path):
    cams = read_4da_calibration(write_json(tmp_path / "calibration.json", FOUR_DA))
    assert list(cams) == ["0"]
    np.testing.assert_allclose(cams["0"].project(np.array([[0.0, 0.0, 0.0]])), [[320.0, 240.0]])
    np.testing.assert_allclose(cams["0"].center, [0.0, 0.0, -2.0])


@pytest.mark.parametrize("entry, message", [
    ({"RT": FOUR_DA["0"]["RT"], "imgSize": [640, 480]}, "camera '0': missing field 'K'"),
    ({**FOUR_DA["0"], "RT": [1, 0, 0]}, "camera '0': field 'RT' must have 12 numbers, got 3"),
    ({**FOUR_DA["0"], "K": ["a"] * 9}, "camera '0': field 'K' is not a numeric array"),
    ({**FOUR_DA["0"], "imgSize": [640]}, r"camera '0': field 'imgSize' must be \[width, height\]"),
    ({**FOUR_DA["0"], "RT": [2, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 2]}, "camera '0': R is not a rotation"),
])
def test_4da_reader_errors_name_file_camera_field(tmp_path, entry, message):
    path = write_json(tmp_path / "calibration.json", {"0": entry})
    with pytest.raises(CalibrationError, match=f"calibration.json: {message}"):
        read_4da_calibration(path)


def test_missing_and_invalid_json(tmp_path):
    with pytest.raises(CalibrationError, match="nope.json: calibration file not found"):
        read_4da_calibration(tmp_path / "nope.json")
    (tmp_path / "bad.json").write_text("{not json")
    with pytest.raises(CalibrationError, match="bad.json: not valid JSON"):
        read_voxelpose_calibration(tmp_path / "bad.json", image_size=(10, 10))
    with pytest.raises(CalibrationError, match="bad.json: not valid JSON"):
        read_panoptic_calibration(tmp_path / "bad.json")


def test_voxelpose_reader_convention_and_errors(tmp_path):
    """T is the camera centre in world millimetres: x_cam = R (X - T)."""
    entry = {"R": np.eye(3).tolist(), "T": [[100.0], [0.0], [-2000.0]], "fx": 500.0, "fy": 500.0,
             "cx": 50.0, "cy": 40.0, "k": [[0.1], [0.0], [0.0]], "p": [[0.0], [0.0]]}
    cams = read_voxelpose_calibration(write_json(tmp_path / "v.json", {"a": entry}), image_size=(100, 80))
    np.testing.assert_allclose(cams["a"].center, [0.1, 0.0, -2.0])
    np.testing.assert_allclose(cams["a"].dist, [0.1, 0, 0, 0, 0])
    seq = read_voxelpose_calibration(write_json(tmp_path / "s.json", {"seq": [entry, entry]}), (100, 80))
    assert list(seq) == ["0", "1"]
    with pytest.raises(CalibrationError, match="v2.json: camera 'a': field 'fx' must be a finite number"):
        read_voxelpose_calibration(write_json(tmp_path / "v2.json", {"a": {**entry, "fx": "big"}}), (100, 80))


def test_panoptic_reader_errors(tmp_path):
    cam = {"name": "00_01", "type": "hd", "resolution": [1920, 1080], "K": np.eye(3).tolist(),
           "distCoef": [0, 0, 0, 0, 0], "R": np.eye(3).tolist(), "t": [[0], [0], [300]]}
    cams = read_panoptic_calibration(write_json(tmp_path / "p.json", {"cameras": [cam]}))
    np.testing.assert_allclose(cams["00_01"].t, [0, 0, 3.0])  # centimetres -> metres
    with pytest.raises(CalibrationError, match="p2.json: camera '00_01': field 'distCoef' must have 5"):
        read_panoptic_calibration(write_json(tmp_path / "p2.json", {"cameras": [{**cam, "distCoef": [0]}]}))
    with pytest.raises(CalibrationError, match="p3.json: expected an object with a 'cameras' list"):
        read_panoptic_calibration(write_json(tmp_path / "p3.json", [cam]))
    with pytest.raises(CalibrationError, match=r"p4.json: no cameras of type \['hd'\]"):
        read_panoptic_calibration(write_json(tmp_path / "p4.json", {"cameras": [{**cam, "type": "vga"}]}))


def test_opencv_yml_round_trip(tmp_path, distorted_camera):
    other = distorted_camera.replace(name="01", t=[0.5, 0.0, 4.0], dist=np.zeros(5))
    cams = {"cam0": distorted_camera, "01": other}
    write_opencv_calibration(cams, tmp_path / "intri.yml", tmp_path / "extri.yml")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["extri.yml", "intri.yml"]  # no temporaries left
    back = read_opencv_calibration(tmp_path / "intri.yml", tmp_path / "extri.yml")
    assert list(back) == ["cam0", "01"]
    for name, cam in cams.items():
        np.testing.assert_array_equal(back[name].K, cam.K)
        np.testing.assert_array_equal(back[name].dist, cam.dist)
        np.testing.assert_allclose(back[name].R, cam.R, atol=1e-15)
        np.testing.assert_array_equal(back[name].t, cam.t)
        assert (back[name].width, back[name].height) == (cam.width, cam.height)


EASYMOCAP_INTRI = """%YAML:1.0
---
names:
  - "1"
K_1: !!opencv-matrix
  rows: 3
  cols: 3
  dt: d
  data: [1000.0, 0.0, 320.0, 0.0, 1000.0, 240.0, 0.0, 0.0, 1.0]
dist_1: !!opencv-matrix
  rows: 1
  cols: 4
  dt: d
  data: [-0.1, 0.01, 0.0, 0.0]
"""
EASYMOCAP_EXTRI = """%YAML:1.0
---
names:
  - "1"
R_1: !!opencv-matrix
  rows: 3
  cols: 1
  dt: d
  data: [0.0, 0.0, 1.5707963267948966]
T_1: !!opencv-matrix
  rows: 3
  cols: 1
  dt: d
  data: [0.0, 0.0, 2.0]
"""


def test_reads_hand_written_easymocap_files(tmp_path):
    (tmp_path / "intri.yml").write_text(EASYMOCAP_INTRI)
    (tmp_path / "extri.yml").write_text(EASYMOCAP_EXTRI)
    with pytest.raises(CalibrationError, match="intri.yml: camera '1': no W_1/H_1 image size"):
        read_opencv_calibration(tmp_path / "intri.yml", tmp_path / "extri.yml")
    cam = read_opencv_calibration(tmp_path / "intri.yml", tmp_path / "extri.yml", image_size=(640, 480))["1"]
    np.testing.assert_allclose(cam.R, [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-12)  # Rodrigues
    np.testing.assert_allclose(cam.dist, [-0.1, 0.01, 0, 0, 0])
    (tmp_path / "extri.yml").write_text(EASYMOCAP_EXTRI.replace("T_1", "X_1"))
    with pytest.raises(CalibrationError, match="extri.yml: camera '1': missing field 'T_1'"):
        read_opencv_calibration(tmp_path / "intri.yml", tmp_path / "extri.yml", image_size=(640, 480))
    (tmp_path / "extri.yml").write_text("not: [yaml")
    with pytest.raises(CalibrationError, match="extri.yml: not a readable OpenCV FileStorage file"):
        read_opencv_calibration(tmp_path / "intri.yml", tmp_path / "extri.yml", image_size=(640, 480))


def test_failed_write_leaves_nothing(tmp_path, distorted_camera):
    with pytest.raises(CalibrationError, match="key 'wrong' holds camera 'cam0'"):
        write_opencv_calibration({"wrong": distorted_camera}, tmp_path / "intri.yml", tmp_path / "extri.yml")
    assert list(tmp_path.iterdir()) == []


def test_camera_from_intrinsics_distortion_models():
    K = [500.0, 0, 320, 0, 500, 240, 0, 0, 1]
    pose = np.eye(4)
    pose[:3, 3] = [0.0, 0.0, -3.0]
    cam = camera_from_intrinsics("cam0", K, [0.1, 0.01, 0.0, 0.0, 0.001], 640, 480, pose)
    np.testing.assert_allclose(cam.center, [0, 0, -3.0])
    assert isinstance(cam, Camera)
    assert not camera_from_intrinsics("cam0", K, [], 640, 480, pose).has_distortion
    assert camera_from_intrinsics("cam0", K, [0.1, 0.0, 0.0, 0.0], 640, 480, pose).dist[0] == 0.1
    ok = camera_from_intrinsics("cam0", K, [0.1, 0, 0, 0, 0, 0, 0, 0], 640, 480, pose, "rational_polynomial")
    assert ok.dist[0] == 0.1
    with pytest.raises(CalibrationError, match="camera 'cam0': rational_polynomial distortion with nonzero k4"):
        camera_from_intrinsics("cam0", K, [0.1, 0, 0, 0, 0, 0.2, 0, 0], 640, 480, pose, "rational_polynomial")
    with pytest.raises(CalibrationError, match="camera 'cam0': plumb_bob distortion needs 4 or 5"):
        camera_from_intrinsics("cam0", K, [0.1] * 8, 640, 480, pose)
    with pytest.raises(CalibrationError, match="camera 'cam0': distortion model 'equidistant'"):
        camera_from_intrinsics("cam0", K, [0.1] * 4, 640, 480, pose, "equidistant")
    with pytest.raises(CalibrationError, match="camera 'cam0': world_T_cam last row"):
        camera_from_intrinsics("cam0", K, [], 640, 480, np.ones((4, 4)))
    with pytest.raises(CalibrationError, match="camera 'cam0': K must have 9 numbers"):
        camera_from_intrinsics("cam0", K[:6], [], 640, 480, pose)
