"""Cameras <-> sensor_msgs/CameraInfo (plumb_bob) + tf2_msgs/TFMessage on /tf_static.

In ROS a calibrated camera is two things: CameraInfo (intrinsics, frame_id `camN_optical_frame`) and a
static transform `world -> camN_optical_frame` (the camera's pose in the world, `R.T`, `-R.T @ t`).
Reading back resolves chains of static transforms (world -> rig -> cam), as tf2 would.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping

import numpy as np
from rosbags.typesys.store import Typestore
from scipy.spatial.transform import Rotation

from avatarpose_core.cameras import CalibrationError, Camera, camera_from_intrinsics, camera_pose_matrix

from .errors import RosMsgError
from .header import make_header
from .typestore import get_typestore

OPTICAL_SUFFIX = "_optical_frame"


def optical_frame(camera_name: str) -> str:
    """The ROS frame id of a camera's optical frame: "cam0" -> "cam0_optical_frame"."""
    return f"{camera_name}{OPTICAL_SUFFIX}"


def camera_name_of(frame_id: str) -> str:
    """The camera name a CameraInfo frame_id stands for: "cam0_optical_frame" -> "cam0" (others as is)."""
    frame_id = frame_id.lstrip("/")
    return frame_id[: -len(OPTICAL_SUFFIX)] if frame_id.endswith(OPTICAL_SUFFIX) else frame_id


def camera_to_camera_info(camera: Camera, stamp_ns: int = 0, *, typestore: Typestore | None = None):
    """A sensor_msgs/CameraInfo (plumb_bob, unrectified monocular: R = I, P = [K | 0]) for `camera`,
    frame_id `<name>_optical_frame`."""
    store = typestore or get_typestore()
    T = store.types
    K = np.asarray(camera.K, dtype=np.float64)
    P = np.concatenate([K, np.zeros((3, 1))], axis=1)
    return T["sensor_msgs/msg/CameraInfo"](
        header=make_header(stamp_ns, optical_frame(camera.name), store),
        height=int(camera.height), width=int(camera.width), distortion_model="plumb_bob",
        d=np.asarray(camera.dist, dtype=np.float64).copy(), k=K.reshape(-1).copy(), r=np.eye(3).reshape(-1),
        p=P.reshape(-1), binning_x=0, binning_y=0,
        roi=T["sensor_msgs/msg/RegionOfInterest"](x_offset=0, y_offset=0, height=0, width=0, do_rectify=False),
    )


def transform_stamped(parent: str, child: str, parent_T_child: np.ndarray, stamp_ns: int = 0, *,
                      typestore: Typestore | None = None):
    """A geometry_msgs/TransformStamped `parent -> child` from a (4, 4) rigid transform (child -> parent)."""
    store = typestore or get_typestore()
    T = store.types
    M = np.asarray(parent_T_child, dtype=np.float64)
    x, y, z, w = Rotation.from_matrix(M[:3, :3]).as_quat()
    return T["geometry_msgs/msg/TransformStamped"](
        header=make_header(stamp_ns, parent, store), child_frame_id=child,
        transform=T["geometry_msgs/msg/Transform"](
            translation=T["geometry_msgs/msg/Vector3"](x=float(M[0, 3]), y=float(M[1, 3]), z=float(M[2, 3])),
            rotation=T["geometry_msgs/msg/Quaternion"](x=float(x), y=float(y), z=float(z), w=float(w))))


def cameras_to_tf_static(cameras: Mapping[str, Camera] | Iterable[Camera], world_frame: str = "world",
                         stamp_ns: int = 0, *, typestore: Typestore | None = None):
    """A tf2_msgs/TFMessage for /tf_static: `world_frame -> <name>_optical_frame` per camera."""
    store = typestore or get_typestore()
    cams = list(cameras.values()) if isinstance(cameras, Mapping) else list(cameras)
    transforms = [transform_stamped(world_frame, optical_frame(c.name), camera_pose_matrix(c), stamp_ns,
                                    typestore=store) for c in cams]
    return store.types["tf2_msgs/msg/TFMessage"](transforms=transforms)


def transform_matrix(transform) -> np.ndarray:
    """(4, 4) child -> parent matrix of a geometry_msgs/Transform (quaternion normalised)."""
    q = np.array([transform.rotation.x, transform.rotation.y, transform.rotation.z, transform.rotation.w])
    norm = np.linalg.norm(q)
    if not np.isfinite(norm) or norm < 1e-9:
        raise RosMsgError(f"transform has an invalid rotation quaternion {q.tolist()}")
    t = np.array([transform.translation.x, transform.translation.y, transform.translation.z], dtype=np.float64)
    if not np.isfinite(t).all():
        raise RosMsgError(f"transform has a non-finite translation {t.tolist()}")
    M = np.eye(4)
    M[:3, :3] = Rotation.from_quat(q / norm).as_matrix()
    M[:3, 3] = t
    return M


class StaticTransforms:
    """The tree of static transforms in one or more TFMessages, resolved to `world_frame` like tf2 does.

    Raises:
        RosMsgError: a frame with two different parents (TF frames have one parent).
    """

    def __init__(self, tf_messages: Iterable, world_frame: str = "world"):
        self.world_frame = world_frame.lstrip("/")
        self._parent: dict[str, tuple[str, np.ndarray]] = {}
        for tf in tf_messages:
            for ts in tf.transforms:
                parent, child = ts.header.frame_id.lstrip("/"), ts.child_frame_id.lstrip("/")
                known = self._parent.get(child)
                if known is not None and known[0] != parent:
                    raise RosMsgError(f"/tf_static: frame {child!r} has two parents, {known[0]!r} and {parent!r}")
                self._parent[child] = (parent, transform_matrix(ts.transform))

    @property
    def links(self) -> dict[str, tuple[str, np.ndarray]]:
        """child frame -> (parent frame, (4, 4) child -> parent), as resolved (a copy)."""
        return dict(self._parent)

    def world_T(self, frame: str) -> np.ndarray:
        """(4, 4) frame -> world_frame, composing the chain world -> ... -> frame.

        Raises:
            RosMsgError: the frame is not connected to world_frame, or the tree has a cycle; names the chain.
        """
        frame = frame.lstrip("/")
        M, chain = np.eye(4), [frame]
        while chain[-1] != self.world_frame:
            link = self._parent.get(chain[-1])
            if link is None:
                raise RosMsgError(f"/tf_static: frame {frame!r} is not connected to {self.world_frame!r} "
                                  f"(chain {' <- '.join(chain)} ends at a frame without a parent)")
            parent, parent_T_child = link
            if parent in chain:
                raise RosMsgError(f"/tf_static: cycle in the transform tree: {' <- '.join([*chain, parent])}")
            M = parent_T_child @ M
            chain.append(parent)
        return M


def cameras_from_ros(camera_infos: Mapping[str, object] | Iterable, tf_static: Iterable | object,
                     world_frame: str = "world") -> dict[str, Camera]:
    """Cameras from their CameraInfo messages and the /tf_static TFMessage(s).

    Args:
        camera_infos: {camera name: CameraInfo}, or CameraInfo messages whose frame_id names the camera
            ("cam0_optical_frame" -> "cam0").
        tf_static: one TFMessage or several (a bag's /tf_static may hold one per publisher).
        world_frame: the frame the cameras are placed in.
    Returns:
        {name: Camera} with R, t world -> camera optical frame.
    Raises:
        RosMsgError: a camera's frame is not connected to world_frame, or its intrinsics are unusable;
            names the camera.
    """
    tfs = [tf_static] if hasattr(tf_static, "transforms") else list(tf_static)
    tree = StaticTransforms(tfs, world_frame)
    infos = (camera_infos.items() if isinstance(camera_infos, Mapping)
             else ((camera_name_of(m.header.frame_id), m) for m in camera_infos))
    cameras: dict[str, Camera] = {}
    for name, info in infos:
        try:
            world_T_cam = tree.world_T(info.header.frame_id)
        except RosMsgError as exc:
            raise RosMsgError(f"camera {name!r}: {exc}") from None
        try:
            cameras[name] = camera_from_intrinsics(name, info.k, info.d, int(info.width), int(info.height),
                                                   world_T_cam, distortion_model=info.distortion_model)
        except CalibrationError as exc:
            raise RosMsgError(f"camera {name!r} (CameraInfo in {info.header.frame_id!r}): {exc}") from exc
    return cameras


def check_camera_info(msg, name: str) -> None:
    """Refuse a CameraInfo whose intrinsics could never make a camera (non-finite or non-positive K,
    non-finite D, a size outside 1..MAX_IMAGE_SIDE, an unsupported distortion model), before it is stored.

    Raises:
        RosMsgError: naming the camera and the field at fault.
    """
    from .images import MAX_IMAGE_SIDE
    width, height = int(msg.width), int(msg.height)
    if not (0 < width <= MAX_IMAGE_SIDE and 0 < height <= MAX_IMAGE_SIDE):
        raise RosMsgError(f"camera {name!r} (CameraInfo in {msg.header.frame_id!r}): size {width}x{height} is "
                          f"outside 1..{MAX_IMAGE_SIDE} px a side")
    try:
        camera_from_intrinsics(name, msg.k, msg.d, width, height, np.eye(4), distortion_model=msg.distortion_model)
    except (CalibrationError, ValueError) as exc:
        raise RosMsgError(f"camera {name!r} (CameraInfo in {msg.header.frame_id!r}): {exc}") from exc
