"""Folder and bag export: contents read back, bytes reproducible, nothing left behind on failure."""
import hashlib
import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from avatarpose_core.cameras import read_opencv_calibration
from avatarpose_core.rosmsg import BagReader
from avatarpose_core.rosmsg.images import image_to_mask, image_to_rgb
from avatarpose_core.rosmsg.keypoints import keypoints_from_msg
from avatarpose_core.rosmsg.people import people_from_msg
from avatarpose_core.synth.errors import SynthError
from avatarpose_core.synth.export import write_bag, write_folder
from avatarpose_core.synth.scene import SceneConfig, make_scene


def make(body_model, motion, **kw):
    config = SceneConfig(cameras=2, frames=2, width=64, height=48, mask_errors=True, seed=4, **kw)
    return make_scene(config, body_model=body_model, motion=motion)


@pytest.fixture(scope="module")
def capture(body_model, pair_motion):
    return make(body_model, pair_motion)


def tree_hash(root: Path) -> str:
    h = hashlib.sha256()
    for p in sorted(root.rglob("*")):
        if p.is_file():
            h.update(str(p.relative_to(root)).encode())
            h.update(p.read_bytes())
    return h.hexdigest()


def test_same_seed_gives_the_same_bytes(tmp_path, body_model, pair_motion):
    for run in ("a", "b"):
        cap = make(body_model, pair_motion)
        write_folder(cap, tmp_path / run / "folder")
        write_bag(cap, tmp_path / run / "bag")
    assert tree_hash(tmp_path / "a") == tree_hash(tmp_path / "b")
    other = make(body_model, pair_motion, image_noise=3.0)
    write_folder(other, tmp_path / "c" / "folder")
    assert tree_hash(tmp_path / "c" / "folder") != tree_hash(tmp_path / "a" / "folder")


def test_folder_reads_back(tmp_path, capture):
    root = write_folder(capture, tmp_path / "out")
    image = cv2.imread(str(root / "images" / "cam1" / "000001.png"))[:, :, ::-1]
    np.testing.assert_array_equal(image, capture.frames[1].views["cam1"].image)
    mask = cv2.imread(str(root / "masks" / "cam0" / "000000.png"), cv2.IMREAD_UNCHANGED)
    np.testing.assert_array_equal(mask, capture.frames[0].views["cam0"].mask)
    cams = read_opencv_calibration(root / "calibration" / "intri.yml", root / "calibration" / "extri.yml")
    for name, cam in capture.cameras.items():
        np.testing.assert_allclose(cams[name].K, cam.K)
        np.testing.assert_allclose(cams[name].R, cam.R, atol=1e-9)
    kp = json.loads((root / "keypoints.json").read_text())
    assert kp["skeleton"] == "body25" and len(kp["frames"]) == 2
    first = kp["frames"][0]["views"]["cam0"]
    ours = capture.frames[0].views["cam0"].keypoints
    assert [p["gt_person"] for p in first] == capture.detection_owner[0]["cam0"]
    np.testing.assert_allclose(np.array(first[0]["points"], float).reshape(-1, 2), ours[0].points, atol=1e-4)
    with np.load(root / "ground_truth.npz") as gt:
        assert gt["body_pose"].shape == (2, 2, 69) and gt["joints"].shape == (2, 2, 24, 3)
        np.testing.assert_allclose(gt["joints"][1, 0], capture.ground_truth[1].people[0].joints)
    with np.load(root / "evaluation.npz") as ev:
        assert ev["instance"].shape == (2, 2, 48, 64)
        np.testing.assert_array_equal(ev["instance"][0, 1], capture.instance[0]["cam1"])
    assert json.loads((root / "scene.json").read_text())["config"]["seed"] == 4


def test_bag_reads_back(tmp_path, capture):
    bag = write_bag(capture, tmp_path / "bag")
    with BagReader(bag) as reader:
        topics = reader.topics
        expected = {"/tf_static", "/groundtruth/people"} | {f"/cam{i}/{t}" for i in range(2)
                                                            for t in ("image_raw", "mask", "camera_info", "keypoints")}
        assert set(topics) == expected
        seen = {}
        for m in reader.messages():
            seen.setdefault(m.topic, []).append(m)
    assert len(seen["/tf_static"]) == 1 and len(seen["/cam0/image_raw"]) == 2
    np.testing.assert_array_equal(image_to_rgb(seen["/cam1/image_raw"][1].msg), capture.frames[1].views["cam1"].image)
    np.testing.assert_array_equal(image_to_mask(seen["/cam0/mask"][0].msg), capture.frames[0].views["cam0"].mask)
    kps = keypoints_from_msg(seen["/cam0/keypoints"][0].msg)
    ours = capture.frames[0].views["cam0"].keypoints
    np.testing.assert_array_equal(np.nan_to_num(kps[0].points), np.nan_to_num(ours[0].points))
    people = people_from_msg(seen["/groundtruth/people"][1].msg)
    np.testing.assert_allclose(people.people[1].body_pose, capture.ground_truth[1].people[1].body_pose, atol=1e-6)


def test_existing_targets_are_refused_and_failures_leave_nothing(tmp_path, body_model, pair_motion):
    capture = make(body_model, pair_motion)
    (tmp_path / "taken").mkdir()
    with pytest.raises(SynthError, match="exists already"):
        write_folder(capture, tmp_path / "taken")
    capture.frames[1].views["cam1"].image = None  # a capture that cannot be written completely
    with pytest.raises(Exception):
        write_folder(capture, tmp_path / "half")
    with pytest.raises(Exception):
        write_bag(capture, tmp_path / "halfbag")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["taken"]
