"""The 4DA Shelf calibration against real OpenPose detections: projected GT lands on the detected joints."""
import numpy as np
import pytest

from avatarpose_core.cameras import read_4da_calibration

# BODY25 part-affinity limbs (joint a, joint b), whose na x nb score matrices follow the joints.
LIMBS_A = [1, 9, 10, 8, 8, 12, 13, 1, 2, 3, 2, 1, 5, 6, 5, 1, 0, 0, 15, 16, 14, 19, 14, 11, 22, 11]
LIMBS_B = [8, 10, 11, 9, 12, 13, 14, 2, 3, 4, 17, 5, 6, 7, 18, 0, 15, 16, 17, 18, 19, 20, 21, 22, 23, 24]
# Shelf-14 joint -> BODY25 joint, for joints both skeletons define alike: ankles, knees, elbows, shoulders.
SHELF_TO_BODY25 = {0: 11, 1: 10, 4: 13, 5: 14, 7: 3, 10: 6, 8: 2, 9: 5}
MIN_SCORE = 0.2


def read_detections(path, width, height):
    """Minimal reader of a 4DA detection file -> per frame, per BODY25 joint, (n, 3) pixels + score."""
    tokens = path.read_text().split()
    num_frames, i, frames = int(tokens[1]), 2, []
    for _ in range(num_frames):
        joints = []
        for _ in range(25):
            n = int(tokens[i])
            v = np.array(tokens[i + 1:i + 1 + 3 * n], dtype=np.float64).reshape(3, n).T
            joints.append(v * [width - 1, height - 1, 1.0])
            i += 1 + 3 * n
        i += sum(len(joints[a]) * len(joints[b]) for a, b in zip(LIMBS_A, LIMBS_B))
        frames.append(joints)
    assert i == len(tokens)
    return frames


def distances_to_detections(cam, gt, detections):
    """Distance from each projected, in-image GT joint to the nearest detection of the same joint."""
    out = []
    for f, joints in enumerate(detections):
        for actor in gt[:, f]:
            if np.isnan(actor).any():
                continue
            uv = cam.project(actor)
            inside = cam.in_image(uv)
            for shelf, body25 in SHELF_TO_BODY25.items():
                cand = joints[body25][joints[body25][:, 2] > MIN_SCORE]
                if inside[shelf] and len(cand):
                    out.append(np.linalg.norm(cand[:, :2] - uv[shelf], axis=1).min())
    return np.array(out)


@pytest.fixture(scope="module")
def shelf(data_dir):
    folder = data_dir / "shelf_4da"
    cams = read_4da_calibration(folder / "shelf" / "calibration.json")
    gt = np.load(folder / "shelf_gt_frames300_600_mm.npz")["gt"] / 1000.0  # (4 actors, 301 frames, 14, 3)
    detections = {name: read_detections(folder / "shelf" / "detection" / f"{name}.txt", cam.width, cam.height)
                  for name, cam in cams.items()}
    return cams, gt, detections


def test_projected_gt_lands_on_openpose_detections(shelf):
    cams, gt, detections = shelf
    medians = {}
    for name, cam in cams.items():
        d = distances_to_detections(cam, gt, detections[name])
        assert len(d) > 3000
        medians[name] = np.median(d)
    # measured: 16.5, 8.8, 9.2, 12.3, 13.0 px (GT and OpenPose place joints a few cm apart by definition)
    assert max(medians.values()) < 20.0, medians
    assert np.median(list(medians.values())) < 15.0, medians


def test_wrong_camera_does_not_fit(shelf):
    """The check can fail: camera 1's calibration against camera 0's detections is ~100 px off."""
    cams, gt, detections = shelf
    assert np.median(distances_to_detections(cams["1"], gt, detections["0"])) > 50.0
