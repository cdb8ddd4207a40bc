"""Importers of recording folders (EasyMocap / AvatarPose layout, 4D Association) into capture bags."""
from __future__ import annotations

import json
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest

from avatarpose_core.cameras import write_opencv_calibration
from avatarpose_core.cameras.rig import camera_ring
from avatarpose_core.capture import PersonKeypoints2D
from avatarpose_core.importers import ImporterError, detect_format, import_to_bag, open_folder
from avatarpose_core.importers.openpose_json import read_easymocap_annots, read_openpose_json, write_openpose_json
from avatarpose_core.rosmsg import read_capture_bag
from avatarpose_core.shared_data import SHARED_DATA

SHELF = SHARED_DATA / "shelf_4da" / "shelf"
W, H = 32, 24


def _people(rng, n=2) -> list[PersonKeypoints2D]:
    out = []
    for i in range(n):
        points = rng.uniform([0, 0], [W - 1, H - 1], (25, 2)).round(3).astype(np.float32)
        scores = rng.uniform(0.3, 1.0, 25).round(3).astype(np.float32)
        points[5], scores[5] = np.nan, 0.0
        out.append(PersonKeypoints2D(points, scores, "body25", person_id=i))
    return out


def _folder(root: Path, cams=("01", "02"), frames=3, images=True, masks=True) -> dict:
    """An EasyMocap folder; returns what was written, per camera and frame."""
    rng = np.random.default_rng(0)
    root.mkdir()
    cameras = {c: cam.replace(name=c) for c, cam in zip(cams, camera_ring(len(cams), width=W, height_px=H).values())}
    write_opencv_calibration(cameras, root / "intri.yml", root / "extri.yml")
    written = {"cameras": cameras, "people": {}, "images": {}, "masks": {}}
    for c in cams:
        for sub, used in (("openpose", True), ("images", images), ("mask", masks)):
            if used:
                (root / sub / c).mkdir(parents=True)
        for f in range(frames):
            people = _people(rng)
            write_openpose_json(people, root / "openpose" / c / f"{f:06d}_keypoints.json")
            written["people"][c, f] = people
            if images:
                rgb = rng.integers(0, 255, (H, W, 3), dtype=np.uint8)
                cv2.imwrite(str(root / "images" / c / f"{f:06d}.png"), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
                written["images"][c, f] = rgb
            if masks:
                mask = np.zeros((H, W), np.uint8)
                mask[4:12, 3 + f: 20] = 255
                cv2.imwrite(str(root / "mask" / c / f"{f:06d}.png"), mask)
                written["masks"][c, f] = mask
    return written


def test_openpose_json_body25_and_coco18_with_missing_joints(tmp_path):
    body25 = [float(v) for j in range(25) for v in (10 + j, 20 + j, 0.0 if j == 3 else 0.5)]
    coco18 = [float(v) for j in range(18) for v in (100 + j, 200 + j, 0.9)]
    (tmp_path / "a_keypoints.json").write_text(json.dumps({"version": 1.3, "people": [
        {"person_id": [4], "pose_keypoints_2d": body25}, {"person_id": [-1], "pose_keypoints_2d": coco18}]}))
    a, b = read_openpose_json(tmp_path / "a_keypoints.json")
    assert (a.skeleton, a.person_id, b.skeleton, b.person_id) == ("body25", 4, "body25", -1)
    assert not a.valid[3] and a.valid.sum() == 24 and a.points[24].tolist() == [34.0, 44.0]
    assert b.valid.sum() == 18 and not b.valid[8]                  # COCO-18 has no MidHip
    assert b.points[16].tolist() == [114.0, 214.0]                # BODY_25 LEye = COCO-18 joint 14
    (tmp_path / "e.json").write_text(json.dumps({"annots": [{"personID": 2, "keypoints": np.reshape(body25, (25, 3)).tolist()}]}))
    (c,) = read_easymocap_annots(tmp_path / "e.json")
    assert c.person_id == 2 and np.array_equal(c.points, a.points, equal_nan=True)


@pytest.mark.parametrize("text, match", [
    ("{\"people\": [", "not valid JSON"),
    ("{\"version\": 1}", "no \"people\" list"),
    ("{\"people\": [{\"pose_keypoints_2d\": [1, 2, 3]}]}", "person 0: 3 keypoint values"),
    ("{\"people\": [{\"face\": []}]}", "person 0 has no \"pose_keypoints_2d\""),
])
def test_malformed_openpose_json_names_the_file(tmp_path, text, match):
    path = tmp_path / "000007_keypoints.json"
    path.write_text(text)
    with pytest.raises(ImporterError, match=match) as err:
        read_openpose_json(path)
    assert str(path) in str(err.value)


def test_easymocap_folder_with_images_and_masks_becomes_a_capture_bag(tmp_path):
    src = tmp_path / "rec"
    written = _folder(src)
    assert detect_format(src) == "easymocap"
    result = import_to_bag(src, tmp_path / "bag", fps=25.0, progress=False)
    assert result.cameras == ["cam01", "cam02"] and result.renamed == {"01": "cam01", "02": "cam02"}
    assert (result.frames, result.has_images, result.has_masks) == (3, True, True)
    bag = read_capture_bag(tmp_path / "bag")
    assert [f.stamp_ns for f in bag.frames] == [0, 40_000_000, 80_000_000]
    for c in ("01", "02"):
        cam, want = bag.cameras[f"cam{c}"], written["cameras"][c]
        np.testing.assert_allclose(cam.K, want.K)
        np.testing.assert_allclose(cam.R, want.R, atol=1e-9)
        np.testing.assert_allclose(cam.t, want.t, atol=1e-9)
        for f, frame in enumerate(bag.frames):
            view = frame[f"cam{c}"]
            np.testing.assert_array_equal(view.image, written["images"][c, f])
            np.testing.assert_array_equal(view.mask, written["masks"][c, f])
            for got, ref in zip(view.keypoints, written["people"][c, f], strict=True):
                np.testing.assert_allclose(got.as_array(), ref.as_array(), atol=1e-3)


def test_videos_instead_of_image_folders(tmp_path):
    src = tmp_path / "rec"
    _folder(src, images=False, masks=False, frames=4)
    (src / "videos").mkdir()
    for c in ("01", "02"):
        video = cv2.VideoWriter(str(src / "videos" / f"{c}.avi"), cv2.VideoWriter_fourcc(*"MJPG"), 25, (W, H))
        for f in range(4):
            video.write(np.full((H, W, 3), 40 * f, np.uint8))
        video.release()
    result = import_to_bag(src, tmp_path / "bag", progress=False)
    assert result.has_images and not result.has_masks
    bag = read_capture_bag(tmp_path / "bag")
    assert [int(np.median(f["cam02"].image)) for f in bag.frames] == pytest.approx([0, 40, 80, 120], abs=3)


def test_a_camera_missing_from_extri_is_named_and_nothing_is_written(tmp_path):
    src = tmp_path / "rec"
    written = _folder(src, images=False, masks=False)
    only = {"01": written["cameras"]["01"]}
    write_opencv_calibration(only, tmp_path / "i.yml", src / "extri.yml")
    with pytest.raises(ImporterError, match=r"extri\.yml.*camera '02'"):
        import_to_bag(src, tmp_path / "bag", progress=False)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["i.yml", "rec"]


def test_frame_count_mismatch_between_cameras_is_named(tmp_path):
    src = tmp_path / "rec"
    _folder(src, images=False, masks=False)
    (src / "openpose" / "02" / "000002_keypoints.json").unlink()
    with pytest.raises(ImporterError, match=r"frame count mismatch.*openpose/01: 3, openpose/02: 2"):
        open_folder(src)


def test_image_count_mismatch_and_stray_keypoint_folder_are_named(tmp_path):
    src = tmp_path / "rec"
    _folder(src, masks=False)
    (src / "images" / "01" / "000001.png").unlink()
    with pytest.raises(ImporterError, match=r"images/01: 2 images but 3 keypoint files"):
        open_folder(src)
    (src / "openpose" / "09").mkdir()
    with pytest.raises(ImporterError, match=r"openpose/09: camera '09' has keypoints but is not in .*intri\.yml"):
        open_folder(src)


def test_malformed_json_halfway_leaves_no_output(tmp_path):
    src = tmp_path / "rec"
    _folder(src)
    bad = src / "openpose" / "02" / "000002_keypoints.json"
    bad.write_text("{\"people\": [{\"pose_keypoints_2d\": [1, 2")
    with pytest.raises(ImporterError, match=str(bad)):
        import_to_bag(src, tmp_path / "bag", progress=False)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rec"]   # no bag, no .partial left
    with pytest.raises(ImporterError, match="neither an EasyMocap folder"):
        detect_format(src / "openpose")


@pytest.mark.skipif(not SHELF.exists(), reason="shared Shelf data (../shared/data/shelf_4da) not present")
def test_4da_detections_import_as_assembled_body25_people(tmp_path):
    from avatarpose_core.cameras import read_4da_calibration
    from avatarpose_core.init.openpose import assemble_people, read_detections

    result = import_to_bag(SHELF, tmp_path / "bag", max_frames=3, progress=False)
    assert (result.frames, result.cameras) == (3, ["cam0", "cam1", "cam2", "cam3", "cam4"])
    bag = read_capture_bag(tmp_path / "bag")
    cal = read_4da_calibration(SHELF / "calibration.json")
    det = read_detections(SHELF / "detection" / "3.txt", cal["3"].width, cal["3"].height)
    for f in range(3):
        want = assemble_people(det[f])
        got = bag.frames[f]["cam3"].keypoints
        assert len(got) == len(want) >= 1
        for g, w in zip(got, want):
            np.testing.assert_allclose(g.as_array(), w.as_array(), rtol=1e-6)
    np.testing.assert_allclose(bag.cameras["cam3"].K, cal["3"].K)


def test_easymocap_annots_instead_of_openpose_json(tmp_path):
    src = tmp_path / "rec"
    written = _folder(src, images=False, masks=False, frames=2)
    for c in ("01", "02"):
        (src / "annots" / c).mkdir(parents=True)
        for f in range(2):
            annots = [{"personID": p.person_id, "keypoints": np.where(p.valid[:, None], p.as_array(), 0.0).tolist()}
                      for p in written["people"][c, f]]
            (src / "annots" / c / f"{f:06d}.json").write_text(json.dumps({"width": W, "height": H, "annots": annots}))
    shutil.rmtree(src / "openpose")
    result = import_to_bag(src, tmp_path / "bag", progress=False)
    assert "annots" in result.source and not result.has_images
    bag = read_capture_bag(tmp_path / "bag")
    for f in range(2):
        for got, want in zip(bag.frames[f]["cam02"].keypoints, written["people"]["02", f], strict=True):
            assert got.person_id == want.person_id
            np.testing.assert_allclose(got.as_array(), want.as_array(), atol=1e-5)


def test_named_mask_folder_of_colour_label_masks(tmp_path):
    src = tmp_path / "rec"
    _folder(src, images=False, masks=False, frames=2)
    for c in ("01", "02"):
        (src / "seg" / c).mkdir(parents=True)
        for f in range(2):
            labels = np.zeros((H, W, 3), np.uint8)
            labels[2:8, 2:10] = (0, 0, 255)     # one person red, the other green (BGR on disk)
            labels[10:20, 12:30] = (0, 200, 0)
            cv2.imwrite(str(src / "seg" / c / f"{f:06d}.png"), labels)
    with pytest.raises(ImporterError, match="no such mask folder"):
        open_folder(src, masks="segmentation")
    import_to_bag(src, tmp_path / "bag", masks="seg", progress=False)
    mask = read_capture_bag(tmp_path / "bag").frames[1]["cam01"].mask
    assert set(np.unique(mask)) == {0, 255} and (mask == 255).sum() == 6 * 8 + 10 * 18
    for c in ("01", "02"):                      # label ids 1 and 2 (a person index image)
        for f in range(2):
            ids = np.zeros((H, W), np.uint8)
            ids[2:8, 2:10], ids[10:20, 12:30] = 1, 2
            cv2.imwrite(str(src / "seg" / c / f"{f:06d}.png"), ids)
    import_to_bag(src, tmp_path / "bag2", masks="seg", progress=False)
    assert (read_capture_bag(tmp_path / "bag2").frames[0]["cam02"].mask == 255).sum() == 6 * 8 + 10 * 18


def test_image_size_comes_from_the_images_when_intri_has_none(tmp_path):
    src = tmp_path / "rec"
    _folder(src, masks=False, frames=1)
    intri = src / "intri.yml"
    intri.write_text("".join(line for line in intri.read_text().splitlines(keepends=True)
                             if not line.startswith(("W_", "H_"))))
    assert "W_01" not in intri.read_text()
    bag = read_capture_bag(import_to_bag(src, tmp_path / "bag", progress=False).output)
    assert (bag.cameras["cam01"].width, bag.cameras["cam01"].height) == (W, H)
    shutil.rmtree(src / "images")
    with pytest.raises(ImporterError, match=r"intri\.yml: no W_<cam>/H_<cam> image sizes, and no images"):
        open_folder(src)
