"""Joint sets and the open model's keypoint regressors: names, bones, and anatomically sensible positions."""
from __future__ import annotations

import pytest
import torch

from avatarpose_core.body import JOINT_SETS, BodyModelError, get_joint_set, load_body_model


@pytest.fixture(scope="module")
def body():
    return load_body_model()


@pytest.fixture(scope="module")
def rest(body):
    z = torch.zeros
    out = body(z(1, 10), z(1, 3), z(1, 69), z(1, 3))
    floor, crown = out.vertices[0, :, 1].min(), out.vertices[0, :, 1].max()
    return out, floor, crown


EXPECTED_SIZES = {"smpl24": 24, "coco17": 17, "coco23": 23, "body25": 25, "skel19": 19, "shelf14": 14}


def test_joint_sets_have_names_and_valid_bones():
    assert set(JOINT_SETS) == set(EXPECTED_SIZES)
    for name, size in EXPECTED_SIZES.items():
        js = get_joint_set(name)
        assert len(js) == len(set(js.names)) == size
        assert js.bones and all(0 <= a < size and 0 <= b < size and a != b for a, b in js.bones)
        touched = {i for bone in js.bones for i in bone}
        assert touched == set(range(size)), f"{name}: every point is drawn"
    assert get_joint_set("coco23").names[17:] == ("left_big_toe", "left_small_toe", "left_heel",
                                                  "right_big_toe", "right_small_toe", "right_heel")
    assert get_joint_set("shelf14").names[12:] == ("Bottom-Head", "Top-Head")
    with pytest.raises(BodyModelError, match="h36m"):
        get_joint_set("h36m")


def test_every_joint_set_regresses_on_any_batch(body, rest):
    out, _, _ = rest
    vertices = out.vertices.expand(3, -1, -1)
    for name, size in EXPECTED_SIZES.items():
        assert body.keypoints(vertices, out.joints.expand(3, -1, -1), name).shape == (3, size, 3)
    with pytest.raises(BodyModelError):
        body.keypoints(vertices, out.joints, "h36m")


def test_rest_pose_keypoints_are_anatomically_placed(body, rest):
    out, floor, crown = rest
    coco = dict(zip(get_joint_set("coco23").names, body.keypoints(out.vertices, out.joints, "coco23")[0]))
    shoulders_y = max(coco["left_shoulder"][1], coco["right_shoulder"][1])
    assert coco["nose"][1] > shoulders_y + 0.1
    assert coco["nose"][2] > coco["left_ear"][2] + 0.05  # the face looks to +Z
    for side, sign in (("left", 1), ("right", -1)):
        for part in ("eye", "ear", "shoulder", "elbow", "wrist", "hip", "knee", "ankle", "heel", "big_toe"):
            assert sign * coco[f"{side}_{part}"][0] > 0.0, f"{side}_{part} on its side"
        assert coco[f"{side}_heel"][1] - floor < 0.05 and coco[f"{side}_big_toe"][1] - floor < 0.05
        assert coco[f"{side}_big_toe"][2] > coco[f"{side}_heel"][2] + 0.15  # toes forward
        assert 0.04 < coco[f"{side}_ankle"][1] - floor < 0.15
        assert coco[f"{side}_hip"][1] > coco[f"{side}_knee"][1] + 0.3 > coco[f"{side}_ankle"][1] + 0.6
    shelf = dict(zip(get_joint_set("shelf14").names, body.keypoints(out.vertices, out.joints, "shelf14")[0]))
    assert shelf["Top-Head"][1] > shelf["Bottom-Head"][1] + 0.15
    assert shelf["Bottom-Head"][1] > shelf["L-Shoulder"][1] + 0.05
    assert abs(shelf["Top-Head"][1] - crown) < 0.01
    body25 = dict(zip(get_joint_set("body25").names, body.keypoints(out.vertices, out.joints, "body25")[0]))
    assert torch.allclose(body25["Neck"], (coco["left_shoulder"] + coco["right_shoulder"]) / 2, atol=1e-5)
    assert torch.allclose(body25["MidHip"], (coco["left_hip"] + coco["right_hip"]) / 2, atol=1e-5)


def test_keypoints_follow_the_pose(body):
    """A bent knee carries the ankle keypoint with it, a lifted arm the wrist (regressors work posed)."""
    betas, orient, pose, transl = (torch.zeros(1, n) for n in (10, 3, 69, 3))
    pose[0, 3 * (4 - 1)] = 1.5  # left knee about +x: the shin swings backwards
    out = body(betas, orient, pose, transl)
    coco = dict(zip(get_joint_set("coco23").names, body.keypoints(out.vertices, out.joints, "coco23")[0]))
    ankle_joint = out.joints[0, 7]
    assert (coco["left_ankle"] - ankle_joint).norm() < 0.04
    assert coco["left_ankle"][2] < -0.3  # behind the body
    assert coco["right_ankle"][2] > -0.05

