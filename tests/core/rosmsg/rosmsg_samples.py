"""Message builders for the rosmsg tests: one message of each type we put in bags."""

import numpy as np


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
