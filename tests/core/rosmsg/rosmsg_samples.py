"""Message builders for the rosmsg tests: one message of each type we put in bags."""

import numpy as np
from scipy.spatial.transform import Rotation

from avatarpose_core.cameras import Camera


def header(store, stamp_ns: int, frame_id: str):
    T = store.types
    sec, nsec = divmod(stamp_ns, 10**9)
    return T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=sec, nanosec=nsec), frame_id=frame_id)


def image_msg(store, stamp_ns: int, width: int = 32, height: int = 24, value: int = 7):
    data = np.full(height * width * 3, value, np.uint8)
    return store.types["sensor_msgs/msg/Image"](
        header=header(store, stamp_ns, "cam0_optical_frame"), height=height, width=width, encoding="rgb8",
        is_bigendian=0, step=width * 3, data=data)


def people_msg(store, stamp_ns: int, track_id: int = 1):
    T = store.types
    person = T["avatarpose_msgs/msg/SMPLPerson"](
        track_id=track_id, body_model="smpl", betas=np.arange(10, dtype=np.float32),
        global_orient=np.array([0.1, 0.2, 0.3], np.float32), body_pose=np.full(69, 0.05, np.float32),
        transl=np.array([1.0, 2.0, 0.9], np.float32), joint_set="smpl24",
        joints=[T["geometry_msgs/msg/Point"](x=float(j), y=0.5, z=1.0) for j in range(24)],
        joint_confidence=np.full(24, 0.8, np.float32), confidence=0.75)
    return T["avatarpose_msgs/msg/SMPLPersonArray"](header=header(store, stamp_ns, "world"), people=[person])


def keypoints_msg(store, stamp_ns: int):
    T = store.types
    kp = T["avatarpose_msgs/msg/PersonKeypoints2D"](
        person_id=2, x=np.arange(17, dtype=np.float32), y=np.arange(17, dtype=np.float32) * 2,
        score=np.full(17, 0.9, np.float32))
    return T["avatarpose_msgs/msg/PersonKeypoints2DArray"](
        header=header(store, stamp_ns, "cam0_optical_frame"), skeleton="coco17", image_width=32,
        image_height=24, people=[kp])


def tf_static_msg(store):
    T = store.types
    tr = T["geometry_msgs/msg/TransformStamped"](
        header=header(store, 0, "world"), child_frame_id="cam0_optical_frame",
        transform=T["geometry_msgs/msg/Transform"](
            translation=T["geometry_msgs/msg/Vector3"](x=1.0, y=2.0, z=3.0),
            rotation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0)))
    return T["tf2_msgs/msg/TFMessage"](transforms=[tr])


def make_camera(name: str, seed: int) -> Camera:
    rng = np.random.default_rng(seed)
    K = np.array([[800.0 + seed, 0.0, 320.5], [0.0, 805.0, 240.25], [0.0, 0.0, 1.0]])
    R = Rotation.from_rotvec(rng.normal(size=3)).as_matrix()
    return Camera(name=name, K=K, dist=np.array([-0.2, 0.05, 0.001, -0.002, 0.01]), R=R,
                  t=rng.normal(size=3) * 2, width=640, height=480)


def assert_same_camera(a: Camera, b: Camera):
    assert (a.name, a.width, a.height) == (b.name, b.width, b.height)
    np.testing.assert_allclose(b.K, a.K)
    np.testing.assert_allclose(b.dist, a.dist)
    np.testing.assert_allclose(b.R, a.R, atol=1e-12)
    np.testing.assert_allclose(b.t, a.t, atol=1e-12)


def standing_person(track_id: int, offset, facing_deg: float = 0.0):
    """An SMPL-24 person whose hips are 0.2 m apart, left hip on the person's left when facing `facing_deg`."""
    from avatarpose_core.body.joint_sets import get_joint_set  # loads the body package (torch)
    from avatarpose_core.people import PersonPose

    joints = np.zeros((24, 3))
    joints[:, 2] = np.linspace(0.9, 1.7, 24)
    a = np.deg2rad(facing_deg)
    left = np.array([-np.sin(a), np.cos(a), 0.0])  # facing (cos a, sin a, 0): left is +90 deg
    names = get_joint_set("smpl24").names
    joints[names.index("left_hip")] = [0, 0, 0.9] + 0.1 * left
    joints[names.index("right_hip")] = [0, 0, 0.92] - 0.1 * left
    joints += offset
    return PersonPose(track_id=track_id, betas=np.zeros(10), global_orient=np.zeros(3), body_pose=np.zeros(69),
                      transl=np.zeros(3), joints=joints)
