"""Camera <-> CameraInfo + /tf_static, including chained static transforms and bag round trips."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from avatarpose_core.cameras import camera_pose_matrix
from avatarpose_core.rosmsg import BagReader, BagWriter, RosMsgError
from avatarpose_core.rosmsg.cameras import (
    camera_to_camera_info,
    cameras_from_ros,
    cameras_to_tf_static,
    transform_stamped,
)

from rosmsg_samples import assert_same_camera, make_camera


def test_cameras_round_trip_through_camera_info_and_tf_static():
    cams = {f"cam{i}": make_camera(f"cam{i}", i) for i in range(3)}
    infos = [camera_to_camera_info(c, 5) for c in cams.values()]
    assert infos[0].header.frame_id == "cam0_optical_frame" and infos[0].distortion_model == "plumb_bob"
    np.testing.assert_allclose(np.asarray(infos[1].p).reshape(3, 4)[:, :3], cams["cam1"].K)
    tf = cameras_to_tf_static(cams)
    assert [(t.header.frame_id, t.child_frame_id) for t in tf.transforms] == [
        ("world", f"cam{i}_optical_frame") for i in range(3)]
    # /tf_static carries the camera's pose in the world: its translation is the camera centre
    c0 = tf.transforms[0].transform.translation
    np.testing.assert_allclose([c0.x, c0.y, c0.z], cams["cam0"].center)
    back = cameras_from_ros(infos, tf)
    assert list(back) == ["cam0", "cam1", "cam2"]
    for name in cams:
        assert_same_camera(cams[name], back[name])
    X = np.random.default_rng(9).normal(size=(10, 3)) + [0, 0, 8]
    np.testing.assert_allclose(back["cam2"].project(X), cams["cam2"].project(X), atol=1e-9)


def test_chained_static_transforms_are_composed(store):
    cam = make_camera("cam0", 4)
    world_T_rig = np.eye(4)
    world_T_rig[:3, :3] = Rotation.from_euler("z", 90, degrees=True).as_matrix()
    world_T_rig[:3, 3] = [1.0, 2.0, 1.5]
    rig_T_cam = np.linalg.inv(world_T_rig) @ camera_pose_matrix(cam)
    T = store.types
    tf_a = T["tf2_msgs/msg/TFMessage"](transforms=[transform_stamped("rig", "cam0_optical_frame", rig_T_cam)])
    tf_b = T["tf2_msgs/msg/TFMessage"](transforms=[transform_stamped("world", "rig", world_T_rig)])
    back = cameras_from_ros({"cam0": camera_to_camera_info(cam)}, [tf_a, tf_b])
    assert_same_camera(cam, back["cam0"])


def test_unconnected_and_bad_cameras_are_named(store):
    cam = make_camera("cam0", 1)
    T = store.types
    orphan = T["tf2_msgs/msg/TFMessage"](transforms=[transform_stamped("rig", "cam0_optical_frame", np.eye(4))])
    with pytest.raises(RosMsgError, match="camera 'cam0'.*not connected to 'world'.*cam0_optical_frame <- rig"):
        cameras_from_ros([camera_to_camera_info(cam)], orphan)
    info = camera_to_camera_info(cam)
    info.distortion_model, info.d = "equidistant", np.array([0.1, 0.0, 0.0, 0.0])
    with pytest.raises(RosMsgError, match="camera 'cam0'.*equidistant"):
        cameras_from_ros([info], cameras_to_tf_static([cam]))
    two_parents = T["tf2_msgs/msg/TFMessage"](transforms=[
        transform_stamped("world", "cam0_optical_frame", np.eye(4)),
        transform_stamped("rig", "cam0_optical_frame", np.eye(4))])
    with pytest.raises(RosMsgError, match="two parents"):
        cameras_from_ros([camera_to_camera_info(cam)], two_parents)


def test_cameras_survive_a_bag(store, tmp_path):
    cams = [make_camera(f"cam{i}", i) for i in range(2)]
    with BagWriter(tmp_path / "bag", typestore=store) as bag:
        bag.write("/tf_static", 0, cameras_to_tf_static(cams))
        for c in cams:
            bag.write(f"/{c.name}/camera_info", 0, camera_to_camera_info(c))
    with BagReader(tmp_path / "bag") as bag:
        assert bag.topics["/tf_static"].qos[0].durability.name == "TRANSIENT_LOCAL"
        assert bag.topics["/cam0/camera_info"].qos[0].reliability.name == "BEST_EFFORT"
        tfs = [m.msg for m in bag.messages(["/tf_static"])]
        infos = [m.msg for m in bag.messages(["/cam0/camera_info", "/cam1/camera_info"])]
    back = cameras_from_ros(infos, tfs)
    for c in cams:
        assert_same_camera(c, back[c.name])
