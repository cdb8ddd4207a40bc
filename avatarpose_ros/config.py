"""The refiner's parameters: one typed dataclass, loadable from YAML (config/refiner.yaml documents each).

The same fields are ROS parameters of the rclpy node, keys of the YAML file and (for the common ones)
command-line options, so a run is described by one config whichever transport carries it.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from .errors import RefinerError

STAGES = ("init", "full")
KEYPOINTS_SOURCES = ("avatarpose", "hri")
#: keypoints_topic of each keypoints_source when left at its default: our array, or REP-155's tracked list.
DEFAULT_KEYPOINTS_TOPICS = {"avatarpose": "keypoints", "hri": "humans/bodies/tracked"}
ROS_DISTROS = ("humble", "iron", "jazzy", "kilted")  # avatarpose_core.rosmsg.typestore.DISTROS


@dataclass
class RefinerConfig:
    """Parameters of the refiner pipeline.

    Attributes:
        cameras: camera namespaces ("cam0", ...); empty: every camera found in a bag (live transports need them).
        world_frame: frame of the outputs and of the camera poses on /tf_static.
        image_topic, mask_topic, keypoints_topic, camera_info_topic: per-camera topic names, relative to the
            camera namespace (an image topic ending in "compressed" carries sensor_msgs/CompressedImage).
        use_images, use_masks: subscribe to images / masks (keypoints alone suffice for the init stage).
        keypoints_source: "avatarpose" (our PersonKeypoints2DArray on keypoints_topic) or "hri" (a ROS4HRI /
            REP-155 body detector per camera: hri_msgs/IdsList on keypoints_topic, default
            `humans/bodies/tracked`, and one hri_msgs/Skeleton2D per body on `humans/bodies/<id>/skeleton2d`
            beside it; docs/ros.md).
        people_in_topic: an upstream tracker's SMPLPersonArray, used instead of keypoints when set.
        calibration: an OpenCV intri.yml/extri.yml folder to use instead of camera_info + /tf_static.
        window: synchronised frames per processing window; stride: frames the window slides by (<= window).
        offline: process a whole bag as one sequence (one window of every frame); the init stage then joins
            the fragments of one person over the whole bag under one id (`stitching.stitch_tracks`).
        slop: seconds within which messages of one frame must lie; queue_size: messages kept per input.
        work_queue: windows waiting for the worker; when full the oldest is dropped (counted, warned).
        camera_timeout: live, seconds (of stamps) after which a silent camera is dropped and the rest go on
            (taken back in when it sends again).
        max_stamp_jump: seconds a stamp may lie ahead of the newest accepted one; beyond, it is refused
            (counted) unless every camera goes there (intake.py). Above what a transport reorders (the DDS
            reader takes up to 64 samples a topic at once: ~2 s at 30 fps).
        max_people: detections kept per camera image (the highest scoring); more are counted and warned.
        stage: "init" (initialisation) or "full" (initialisation, then avatar-guided refinement).
        preset: name of the init stage's preset ("default", "joints").
        refine_preset: the refinement's preset ("cpu_fast": 2 CPU cores; "gpu_quality": one GPU).
        avatar_timeout: seconds (of stamps) after which a person not seen loses their kept avatar.
        seed: seed of the refinement (runs repeat exactly for a fixed seed on one torch thread).
        progress: progress bars of the long work (avatar learning, pose refinement).
        body_model: path of a SMPL model file; empty: the bundled open model.
        device: torch device of the stages ("cpu", "cuda").
        publish_tf: a REP-155 TF frame body_<id> per person on /tf.
        overlay_camera: camera whose image gets the skeletons drawn on /avatarpose/overlay ("" none,
            "auto" the first camera).
        output_prefix: namespace of the outputs (/avatarpose/people, /avatarpose/markers, ...).
        sensor_qos: QoS of the image, mask and camera_info subscriptions: "sensor_data" (best effort, matches
            every camera driver) or "reliable" (lossless, needs reliable publishers: bag replays, tests).
        output_spread: live transports: frame periods over which a window's outputs are spread, frame by
            frame, so that ROS's default depth-10 subscribers lose none of them (0: all at once; 1: the last
            frame's outputs go out at most one frame period later than at once; `stride`: at the input
            frame rate). Bag runs are not paced.
        ros_distro: the ROS 2 distro whose layouts and type hashes `--dds` puts on the wire ("humble",
            "iron", "jazzy", "kilted"): rmw_dds_common's Gid on ros_discovery_info is 24 bytes up to
            Humble, 16 from Iron.
    """

    cameras: list[str] = field(default_factory=list)
    world_frame: str = "world"
    image_topic: str = "image_raw"
    mask_topic: str = "mask"
    keypoints_topic: str = "keypoints"
    camera_info_topic: str = "camera_info"
    use_images: bool = True
    use_masks: bool = True
    keypoints_source: str = "avatarpose"
    people_in_topic: str = ""
    calibration: str = ""
    window: int = 16
    stride: int = 16
    offline: bool = False
    slop: float = 0.01
    queue_size: int = 30
    work_queue: int = 4
    camera_timeout: float = 0.5
    max_people: int = 20
    max_stamp_jump: float = 10.0
    stage: str = "init"
    preset: str = "default"
    refine_preset: str = "cpu_fast"
    avatar_timeout: float = 5.0
    seed: int = 0
    progress: bool = False
    body_model: str = ""
    device: str = "cpu"
    publish_tf: bool = True
    overlay_camera: str = "auto"
    output_prefix: str = "/avatarpose"
    sensor_qos: str = "sensor_data"
    output_spread: float = 1.0
    ros_distro: str = "humble"

    def __post_init__(self) -> None:
        self.cameras = [str(c).strip("/") for c in self.cameras]
        if self.stage not in STAGES:
            raise RefinerError(f"stage must be one of {', '.join(STAGES)}, got {self.stage!r}")
        if self.window < 1 or not 1 <= self.stride <= self.window:
            raise RefinerError(f"need window >= 1 and 1 <= stride <= window, got window {self.window}, "
                               f"stride {self.stride}")
        if self.slop <= 0:
            raise RefinerError(f"slop must be > 0 seconds (message_filters never matches at 0), got {self.slop}")
        if self.queue_size < 1 or self.work_queue < 1 or self.max_people < 1:
            raise RefinerError(f"queue_size, work_queue and max_people must be >= 1, got {self.queue_size}, "
                               f"{self.work_queue}, {self.max_people}")
        if self.keypoints_source not in KEYPOINTS_SOURCES:
            raise RefinerError(f"keypoints_source must be one of {', '.join(KEYPOINTS_SOURCES)}, "
                               f"got {self.keypoints_source!r}")
        if self.keypoints_topic in DEFAULT_KEYPOINTS_TOPICS.values():  # a default follows the source
            self.keypoints_topic = DEFAULT_KEYPOINTS_TOPICS[self.keypoints_source]
        if self.sensor_qos not in ("sensor_data", "reliable"):
            raise RefinerError(f"sensor_qos must be sensor_data or reliable, got {self.sensor_qos!r}")
        if self.avatar_timeout <= 0:
            raise RefinerError(f"avatar_timeout must be > 0 seconds, got {self.avatar_timeout}")
        if self.max_stamp_jump <= 0:
            raise RefinerError(f"max_stamp_jump must be > 0 seconds, got {self.max_stamp_jump}")
        if self.camera_timeout <= 0:
            raise RefinerError(f"camera_timeout must be > 0 seconds, got {self.camera_timeout}")
        if not 0 <= self.output_spread <= 1000:
            raise RefinerError(f"output_spread must be 0..1000 frame periods, got {self.output_spread}")
        if self.ros_distro not in ROS_DISTROS:
            raise RefinerError(f"ros_distro must be one of {', '.join(ROS_DISTROS)}, got {self.ros_distro!r}")
        check_device(self.device)

    def topic(self, camera: str, suffix: str) -> str:
        """The absolute topic of a camera stream: ("cam0", "image_raw") -> "/cam0/image_raw"."""
        return f"/{camera}/{suffix.strip('/')}"

    def output(self, name: str) -> str:
        return f"{self.output_prefix.rstrip('/')}/{name}"

    def replace(self, **changes: Any) -> RefinerConfig:
        """A copy with `changes` applied (None values ignored), validated again."""
        return dataclasses.replace(self, **{k: v for k, v in changes.items() if v is not None})

    @classmethod
    def from_dict(cls, values: dict[str, Any], *, source: str = "config") -> RefinerConfig:
        """Build from a mapping; unknown keys or wrong types are refused, naming `source`."""
        known = {f.name: f for f in dataclasses.fields(cls)}
        if unknown := sorted(set(values) - set(known)):
            raise RefinerError(f"{source}: unknown parameter(s) {', '.join(unknown)}; known: {', '.join(known)}")
        checked = {}
        for key, value in values.items():
            default = getattr(cls(), key)
            if isinstance(default, bool) and not isinstance(value, bool):
                raise RefinerError(f"{source}: {key} must be true or false, got {value!r}")
            if isinstance(default, list):
                if not isinstance(value, list):
                    raise RefinerError(f"{source}: {key} must be a list, got {value!r}")
            elif isinstance(default, (int, float)) and not isinstance(default, bool):
                if isinstance(value, bool) or not isinstance(value, (int, float)):
                    raise RefinerError(f"{source}: {key} must be a number, got {value!r}")
                if value != value:  # NaN passes every range check below and breaks what uses it
                    raise RefinerError(f"{source}: {key} must be a number, got NaN")
                if isinstance(default, int) and not float(value).is_integer():
                    raise RefinerError(f"{source}: {key} must be an integer, got {value!r}")
                value = type(default)(value)
            elif isinstance(default, str) and not isinstance(value, str):
                raise RefinerError(f"{source}: {key} must be a string, got {value!r}")
            checked[key] = value
        try:
            return cls(**checked)
        except RefinerError as exc:
            raise RefinerError(f"{source}: {exc}") from None

    @classmethod
    def from_yaml(cls, path: str | Path) -> RefinerConfig:
        """Load `path`: plain `key: value`, or ROS 2's `node_name: {ros__parameters: {...}}` layout."""
        path = Path(path)
        try:
            text = path.read_text(encoding="utf-8")
            data = yaml.safe_load(text) or {}
        except (OSError, UnicodeDecodeError, yaml.YAMLError) as exc:
            raise RefinerError(f"cannot read refiner parameters {path}: {exc}") from exc
        if not text:  # what a failed copy or write leaves; a file of comments only is the defaults
            raise RefinerError(f"{path}: the parameters file is empty")
        if not isinstance(data, dict):
            raise RefinerError(f"{path}: expected a mapping of parameters, got {type(data).__name__}")
        if len(data) == 1 and isinstance(next(iter(data.values())), dict):
            inner = next(iter(data.values()))
            data = inner.get("ros__parameters", inner)
        return cls.from_dict(data, source=str(path))

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def check_device(device: str) -> None:
    """Refuse a torch device that does not exist here before anything runs or is written."""
    import torch

    try:
        parsed = torch.device(device)
    except (RuntimeError, ValueError):
        raise RefinerError(f"device {device!r} is not a torch device (use cpu, cuda or cuda:N)") from None
    if parsed.type == "cuda":
        if not torch.cuda.is_available():
            raise RefinerError(f"device {device!r}: torch sees no CUDA GPU here (torch {torch.__version__}); "
                               "use --device cpu")
        if parsed.index is not None and parsed.index >= torch.cuda.device_count():
            raise RefinerError(f"device {device!r}: only {torch.cuda.device_count()} CUDA device(s) here")
    elif parsed.type != "cpu":
        raise RefinerError(f"device {device!r}: only cpu and cuda are supported")
