"""The bundled sample bag (bags/handshake_18_01_19_01) is complete, small and consistent."""
from pathlib import Path

import numpy as np

from avatarpose_core.rosmsg import BagReader
from avatarpose_core.rosmsg.cameras import cameras_from_ros
from avatarpose_core.rosmsg.images import image_to_mask, image_to_rgb
from avatarpose_core.rosmsg.keypoints import keypoints_from_msg
from avatarpose_core.rosmsg.people import people_from_msg

BAG = Path(__file__).resolve().parents[3] / "bags" / "handshake_18_01_19_01"


def test_sample_bag_is_small_and_complete():
    assert sum(p.stat().st_size for p in BAG.iterdir()) <= 15 * 2**20
    with BagReader(BAG) as reader:
        messages = {}
        for m in reader.messages():
            messages.setdefault(m.topic, []).append(m)
    cams = [f"cam{i}" for i in range(4)]
    for cam in cams:
        for kind in ("image_raw", "mask", "camera_info", "keypoints"):
            assert len(messages[f"/{cam}/{kind}"]) == 16, (cam, kind)
    assert len(messages["/groundtruth/people"]) == 16 and len(messages["/tf_static"]) == 1
    infos = {cam: messages[f"/{cam}/camera_info"][0].msg for cam in cams}
    cameras = cameras_from_ros(infos, messages["/tf_static"][0].msg)
    stamps = [m.stamp_ns for m in messages["/groundtruth/people"]]
    assert np.allclose(np.diff(stamps), 1e9 / 30, atol=1)
    for i in (0, 15):
        truth = people_from_msg(messages["/groundtruth/people"][i].msg)
        assert len(truth.people) == 2
        # The two people are in close contact: some joints of the two are within 25 cm.
        a, b = (p.joints for p in truth.people)
        assert np.linalg.norm(a[:, None] - b[None], axis=2).min() < 0.25
        for cam in cams:
            image = image_to_rgb(messages[f"/{cam}/image_raw"][i].msg)
            mask = image_to_mask(messages[f"/{cam}/mask"][i].msg)
            assert image.shape == (192, 256, 3) and mask.shape == (192, 256)
            camera = next(c for c in cameras.values() if c.name == cam)
            for person in truth.people:  # the people project inside the mask
                uv = np.rint(camera.project(person.joints[[0, 3, 6, 9, 12]])).astype(int)
                assert (mask[uv[:, 1], uv[:, 0]] == 255).mean() >= 0.6
            people = keypoints_from_msg(messages[f"/{cam}/keypoints"][i].msg)
            assert 1 <= len(people) <= 2 and all(p.skeleton == "body25" for p in people)
            assert all(p.person_id == -1 for p in people)  # identities are for the tracker to find
