"""Capture types: validation with errors naming the camera/frame, missing joints, stacking, windows."""
import numpy as np
import pytest

from avatarpose_core.cameras import Camera
from avatarpose_core.capture import CaptureError, CaptureWindow, MultiViewFrame, PersonKeypoints2D, ViewFrame


def camera(name="cam0", width=64, height=48, tz=3.0):
    return Camera(name=name, K=[[50.0, 0, 31.5], [0, 50.0, 23.5], [0, 0, 1]], dist=np.zeros(5), R=np.eye(3),
                  t=[0.0, 0.0, tz], width=width, height=height)


def person(j=17, person_id=-1, skeleton="coco17"):
    return PersonKeypoints2D(points=np.arange(2 * j, dtype=np.float64).reshape(j, 2), scores=np.full(j, 0.9),
                             skeleton=skeleton, person_id=person_id)


def test_keypoints_are_float32_and_missing_joints_are_reported():
    kp = person()
    assert kp.points.dtype == np.float32 and kp.scores.dtype == np.float32
    kp.points[3] = np.nan
    kp.scores[5] = 0.0
    valid = kp.valid
    assert valid.sum() == 15 and not valid[3] and not valid[5]
    a = kp.as_array()
    assert a.shape == (17, 3) and a.dtype == np.float32
    assert a[3, 2] == 0.0 and a[5, 2] == 0.0 and a[0, 2] == pytest.approx(0.9)
    again = PersonKeypoints2D.from_array(a, "coco17", person_id=4)
    np.testing.assert_array_equal(again.valid, valid)
    assert again.person_id == 4


@pytest.mark.parametrize("kwargs, message", [
    (dict(points=np.zeros((17, 3)), scores=np.ones(17)), r"points must have shape \(J, 2\)"),
    (dict(points=np.zeros((17, 2)), scores=np.ones(16)), r"scores must have shape \(17,\)"),
    (dict(points=np.full((2, 2), np.inf), scores=np.ones(2)), "points contain inf"),
    (dict(points=np.zeros((2, 2)), scores=-np.ones(2)), "scores must be finite and >= 0"),
    (dict(points=np.zeros((2, 2)), scores=np.ones(2), skeleton=""), "skeleton must be a non-empty"),
    (dict(points=np.zeros((2, 2)), scores=np.ones(2), person_id=1.5), "person_id must be an int"),
])
def test_invalid_keypoints(kwargs, message):
    kwargs.setdefault("skeleton", "coco17")
    with pytest.raises(CaptureError, match=message):
        PersonKeypoints2D(**kwargs)


def test_view_frame_checks_image_and_mask_against_the_camera():
    cam = camera()
    view = ViewFrame(cam, image=np.zeros((48, 64, 3), np.uint8), mask=np.ones((48, 64), bool),
                     keypoints=[person(), person(person_id=2)])
    assert view.name == "cam0" and view.num_people == 2
    assert view.mask.dtype == np.uint8 and set(np.unique(view.mask)) == {255}
    stacked = view.keypoints_array()
    assert stacked.shape == (2, 17, 3) and stacked.dtype == np.float32
    assert ViewFrame(cam).keypoints_array(num_joints=17).shape == (0, 17, 3)
    with pytest.raises(CaptureError, match=r"camera 'cam0': image must have shape \(48, 64, 3\)"):
        ViewFrame(cam, image=np.zeros((64, 48, 3), np.uint8))
    with pytest.raises(CaptureError, match="camera 'cam0': image must be a np.uint8 array"):
        ViewFrame(cam, image=np.zeros((48, 64, 3), np.float32))
    with pytest.raises(CaptureError, match=r"camera 'cam0': mask must have shape \(48, 64\)"):
        ViewFrame(cam, mask=np.zeros((48, 64, 3), np.uint8))
    with pytest.raises(CaptureError, match="camera 'cam0': keypoints must be PersonKeypoints2D"):
        ViewFrame(cam, keypoints=[np.zeros((17, 3))])
    mixed = ViewFrame(cam, keypoints=[person(), person(j=25, skeleton="body25")])
    with pytest.raises(CaptureError, match="camera 'cam0': people have different skeletons"):
        mixed.keypoints_array()


def test_multi_view_frame_and_window():
    cams = {n: camera(n, tz=3.0 + i) for i, n in enumerate(["cam0", "cam1"])}
    frames = [MultiViewFrame(i, 1_000_000 * i, {n: ViewFrame(c, keypoints=[person()] * i) for n, c in cams.items()})
              for i in range(3)]
    assert frames[2].num_people() == {"cam0": 2, "cam1": 2}
    assert frames[1]["cam1"].camera is cams["cam1"] and frames[0].camera_names == ["cam0", "cam1"]
    with pytest.raises(CaptureError, match=r"frame 0: no view from camera 'cam9'"):
        frames[0]["cam9"]
    window = CaptureWindow.from_frames(frames)
    assert list(window.cameras) == ["cam0", "cam1"] and len(window) == 3
    np.testing.assert_array_equal(window.stamps_ns, [0, 1_000_000, 2_000_000])
    assert [f.index for f in window] == [0, 1, 2]
    with pytest.raises(CaptureError, match="frame 0: stamp 0 ns is earlier than the previous frame's"):
        CaptureWindow(cams, [frames[1], frames[0]])
    with pytest.raises(CaptureError, match="frame 0: camera 'cam1' differs from the rig's calibration"):
        CaptureWindow({"cam0": cams["cam0"], "cam1": camera("cam1", tz=9.0)}, frames)
    with pytest.raises(CaptureError, match=r"frame 0: camera 'cam1' is not in the window's rig \['cam0'\]"):
        CaptureWindow({"cam0": cams["cam0"]}, frames)


def test_multi_view_frame_validation():
    view = ViewFrame(camera("cam0"))
    with pytest.raises(CaptureError, match="frame 3: view key 'cam1' holds camera 'cam0'"):
        MultiViewFrame(3, 0, {"cam1": view})
    with pytest.raises(CaptureError, match="stamp_ns must be an int"):
        MultiViewFrame(3, 0.5, {"cam0": view})
    with pytest.raises(CaptureError, match="frame 3, camera 'cam0': expected a ViewFrame"):
        MultiViewFrame(3, 0, {"cam0": "image.png"})
