"""`refiner import`: the recordings users hold -> a bag -> `refiner --bag` -> people.

The EasyMocap-layout folder is written from the real Shelf capture: OpenPose JSON per frame and camera made
from 4D Association's released OpenPose detections (assembled into people), the calibration written as
intri.yml/extri.yml; the same detections are also imported directly in the 4D Association format.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from avatarpose_core.rosmsg import BagReader, people_from_msg
from avatarpose_core.shared_data import SHARED_DATA
from avatarpose_ros.cli import main

SHELF = SHARED_DATA / "shelf_4da" / "shelf"
FRAMES = 8
pytestmark = pytest.mark.skipif(not SHELF.exists(), reason="shared Shelf data (../shared/data/shelf_4da) not present")


def shelf_as_easymocap(root: Path, frames: int = FRAMES) -> Path:
    """An EasyMocap folder (intri.yml, extri.yml, openpose/<cam>/<frame>_keypoints.json) of Shelf's first frames."""
    from avatarpose_core.cameras import read_4da_calibration, write_opencv_calibration
    from avatarpose_core.importers.openpose_json import write_openpose_json
    from avatarpose_core.init.openpose import assemble_people, read_detections

    root.mkdir(parents=True)
    cameras = read_4da_calibration(SHELF / "calibration.json")
    write_opencv_calibration(cameras, root / "intri.yml", root / "extri.yml")
    for name, cam in cameras.items():
        (root / "openpose" / name).mkdir(parents=True)
        detections = read_detections(SHELF / "detection" / f"{name}.txt", cam.width, cam.height)
        for f in range(frames):
            write_openpose_json(assemble_people(detections[f]), root / "openpose" / name / f"{300 + f:06d}_keypoints.json")
    return root


def _people(bag: Path) -> list:
    with BagReader(bag) as reader:
        return [people_from_msg(m) for _, _, _, m in reader.messages(["/avatarpose/people"])]


def _import_and_replay(folder: Path, tmp_path: Path, capsys, *extra: str) -> list:
    assert main(["import", str(folder), "--out", str(tmp_path / "bag"), "--no-progress", *extra]) == 0
    out = capsys.readouterr().out
    assert "cameras cam0, cam1, cam2, cam3, cam4" in out and f"{FRAMES} frames" in out
    assert "camera '0' is /cam0 in the bag" in out
    assert main(["--bag", str(tmp_path / "bag"), "--out", str(tmp_path / "people"), "--preset", "joints",
                 "--no-progress"]) == 0
    return _people(tmp_path / "people")


def test_easymocap_folder_of_real_openpose_json_gives_tracked_people(tmp_path, capsys):
    folder = shelf_as_easymocap(tmp_path / "shelf_easymocap")
    people = _import_and_replay(folder, tmp_path, capsys)
    assert len(people) == FRAMES
    assert all(len(f.people) >= 2 for f in people)            # Shelf's opening frames hold two actors
    heights = np.array([np.nanmax(p.joints[:, 2]) for f in people for p in f.people])
    assert ((heights > 1.2) & (heights < 2.2)).all()           # standing people, metres, Z up


def test_the_4da_format_imported_directly_gives_the_same_people(tmp_path, capsys):
    for sub in ("a", "b"):
        (tmp_path / sub).mkdir()
    direct = _import_and_replay(SHELF, tmp_path / "a", capsys, "--max-frames", str(FRAMES))
    via_json = _import_and_replay(shelf_as_easymocap(tmp_path / "f"), tmp_path / "b", capsys)
    for a, b in zip(direct, via_json, strict=True):
        assert len(a.people) == len(b.people)
        np.testing.assert_allclose(a.joints_array(), b.joints_array(), atol=0.01)  # JSON keeps 3 decimals


def test_import_errors_name_the_file_and_leave_nothing(tmp_path, capsys):
    folder = shelf_as_easymocap(tmp_path / "rec", frames=2)
    bad = folder / "openpose" / "3" / "000301_keypoints.json"
    bad.write_text("{\"people\": [{\"pose_keypoints_2d\": [1, 2, 0.5]}]}")
    assert main(["import", str(folder), "--out", str(tmp_path / "bag"), "--no-progress"]) == 1
    err = capsys.readouterr().err
    assert str(bad) in err and "3 keypoint values" in err and not (tmp_path / "bag").exists()
    assert main(["import", str(folder / "openpose"), "--out", str(tmp_path / "bag"), "--no-progress"]) == 1
    assert "neither an EasyMocap folder" in capsys.readouterr().err
