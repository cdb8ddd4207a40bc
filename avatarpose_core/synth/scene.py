"""Synthetic close-interaction captures: people from a motion, posed by the body model, rendered into a
ring of cameras in a textured room, with detector-like 2D keypoints and SAM-Track-like union masks.

`make_scene(SceneConfig(...)) -> SynthCapture` is deterministic: the same config (seed included) gives the
same arrays. The capture holds what a real capture would (frames with images, masks, keypoints), the
ground truth (SMPL parameters and joints), and evaluation-only per-person instance and depth maps.
"""
from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from avatarpose_core.cameras.camera import Camera
from avatarpose_core.cameras.rig import look_at_rotation, pinhole_intrinsics
from avatarpose_core.capture import MultiViewFrame, PersonKeypoints2D, ViewFrame
from avatarpose_core.people import PeopleFrame, PersonPose
from avatarpose_core.synth.clothing import clothing_offsets, dress, sample_style
from avatarpose_core.synth.clutter import phantom_detections, plan_phantoms
from avatarpose_core.synth.detector import DetectorNoise, detect
from avatarpose_core.synth.errors import SynthError
from avatarpose_core.synth.masks import MaskErrors, degrade_mask
from avatarpose_core.synth.raster import vertex_normals
from avatarpose_core.synth.render import PersonMesh, render_background, render_view
from avatarpose_core.synth.surface import Subdivision, midpoint_subdivision
from avatarpose_core.synth.texture import (Lighting, PersonAppearance, Room, face_regions, make_room,
                                           sample_appearances)

log = logging.getLogger(__name__)

#: Stamps start here (2023-11-14T22:13:20Z): a plausible ROS time, fixed for reproducible bags.
BASE_STAMP_NS = 1_700_000_000 * 10**9
SKELETONS = ("body25", "coco17")
#: Offsets beyond this (metres) fold the clothed surface over itself in the body's creases.
MAX_CLOTHING = 0.2
#: Mixed with a person's appearance seed to seed their clothing style (its own stream: dressing people
#: leaves the cameras, looks and noise of a scene as they are).
CLOTHING_STREAM = 0xC107
CLUTTER_STREAM = 0xC1A7   # phantoms (spurious people) draw from their own stream: other draws stay as they were


@dataclass(frozen=True)
class SceneConfig:
    """What to synthesise.

    Attributes:
        people: number of people (procedural motions; a BVH motion has one person per file).
        cameras: number of cameras on the ring (4-8 typical).
        frames: frames to render; fps: frame rate of the capture.
        width, height: image size in pixels.
        motion: BVH file paths (one per person) or a single procedural motion name.
        start: start time in the motion, seconds; None centres the window on the closest contact.
        distortion: give the cameras realistic lens distortion (k1 in [-0.15, -0.05], small k2, p).
        detector_noise: a DetectorNoise level name ("clean", "real") or a DetectorNoise.
        skeleton: keypoint joint set of the simulated detector ("body25" or "coco17").
        mask_errors: degrade the union masks (MaskErrors defaults); False gives exact masks.
        image_noise: std of the sensor noise, in 8-bit levels.
        clothing: metres, amplitude of loose clothing (synth.clothing): the people seen are the posed body
            pushed outwards along its normals by a smooth person-specific field (largest on the torso and
            hips); 0 renders the bare body mesh. Ground truth and detector keypoints stay the body's.
        subdivide: render each person's mesh once midpoint-subdivided (4x the triangles; with clothing the
            finer surface is displaced too, so it is tessellated unlike the fitted body model).
        group: procedural motions only: the people beyond the touching pair form a close group with it
            (a second touching pair, someone standing right beside them; 2 to 5 people) instead of
            bystanders 1.6-2.4 m away (`synth.procedural`).
        seed: seeds cameras, appearance, detector and mask noise (and procedural motions).
    """

    people: int = 2
    cameras: int = 4
    frames: int = 16
    fps: float = 30.0
    width: int = 256
    height: int = 192
    motion: tuple[str, ...] = ("hug",)
    start: float | None = None
    distortion: bool = False
    detector_noise: str | DetectorNoise = "real"
    skeleton: str = "body25"
    mask_errors: bool = False
    image_noise: float = 2.0
    clothing: float = 0.0
    subdivide: bool = False
    seed: int = 0
    group: bool = False

    def validate(self) -> None:
        for name in ("people", "cameras", "frames", "width", "height"):
            value = getattr(self, name)
            if not isinstance(value, int) or value < 1:
                raise SynthError(f"SceneConfig.{name} must be a positive int, got {value!r}")
        if self.width < 16 or self.height < 16:
            raise SynthError(f"SceneConfig size {self.width}x{self.height} is too small (min 16x16)")
        if not self.fps > 0:
            raise SynthError(f"SceneConfig.fps must be positive, got {self.fps!r}")
        if not 0.0 <= self.clothing <= MAX_CLOTHING:  # also refuses NaN
            raise SynthError(f"SceneConfig.clothing must be in [0, {MAX_CLOTHING}] metres, got {self.clothing!r}")
        if self.skeleton not in SKELETONS:
            raise SynthError(f"SceneConfig.skeleton must be one of {SKELETONS}, got {self.skeleton!r}")
        if not self.motion:
            raise SynthError("SceneConfig.motion is empty: give BVH paths or a procedural motion name")
        if isinstance(self.detector_noise, str):
            try:
                DetectorNoise.level(self.detector_noise)
            except ValueError as exc:
                raise SynthError(f"SceneConfig.detector_noise: {exc}") from None

    @property
    def noise(self) -> DetectorNoise:
        d = self.detector_noise
        return DetectorNoise.level(d) if isinstance(d, str) else d


@dataclass
class SynthCapture:
    """A rendered synthetic capture.

    Attributes:
        config: what it was made from; motion_name: the motion's name.
        cameras: camera name -> Camera ("cam0", ...).
        frames: one MultiViewFrame per frame (images, union masks, detected keypoints: in random order
            and with person_id -1, as a detector gives them).
        ground_truth: one PeopleFrame per frame (SMPL parameters, 24 SMPL joints; track_id = person index).
        gt_keypoints: per frame (P, J, 3) world keypoints in `skeleton` order (what the detector saw).
        instance: per frame, camera name -> (H, W) int16 person index (-1 none). Evaluation only.
        depth: per frame, camera name -> (H, W) float32 depth (+inf none). Evaluation only.
        detection_owner: per frame, camera name -> the person index of each detection of that view
            (parallel to `frames[t].views[name].keypoints`). Evaluation only.
        skeleton: keypoint joint set.
    """

    config: SceneConfig
    motion_name: str
    cameras: dict[str, Camera]
    frames: list[MultiViewFrame]
    ground_truth: list[PeopleFrame]
    gt_keypoints: list[np.ndarray]
    instance: list[dict[str, np.ndarray]] = field(default_factory=list)
    depth: list[dict[str, np.ndarray]] = field(default_factory=list)
    detection_owner: list[dict[str, list[int]]] = field(default_factory=list)
    skeleton: str = "body25"

    def detections_by_person(self, frame: int, camera: str) -> dict[int, PersonKeypoints2D]:
        """Ground-truth person index -> that person's detection in one view (evaluation only)."""
        view = self.frames[frame].views[camera]
        return dict(zip(self.detection_owner[frame][camera], view.keypoints))

    def person_mask(self, frame: int, camera: str, person: int) -> np.ndarray:
        """(H, W) bool exact mask of one person (evaluation only)."""
        return self.instance[frame][camera] == person


def studio_ring(count: int, target: np.ndarray, width: int, height: int, rng: np.random.Generator, *,
                radius: tuple[float, float] = (3.0, 4.5), elevation: tuple[float, float] = (1.5, 2.5),
                hfov_deg: tuple[float, float] = (52.0, 62.0), distortion: bool = False) -> dict[str, Camera]:
    """`count` cameras around `target`, looking at it, each placed and built a little differently (as in a
    real studio, unlike the regular `cameras.rig.camera_ring`): jittered azimuth, distance, height, focal
    length and principal point.

    Args:
        target: (3,) world point the cameras look at (the people's centre at ~1 m height).
        radius, elevation: ranges (metres) of horizontal distance and camera height above the floor.
        hfov_deg: range of the horizontal field of view; square pixels, principal point near the centre.
        distortion: draw plumb_bob coefficients of a typical wide lens.
    """
    cams = {}
    azimuth0 = rng.uniform(0, 2 * np.pi)
    for i in range(count):
        az = azimuth0 + 2 * np.pi * i / count + rng.uniform(-0.15, 0.15)
        r, z = rng.uniform(*radius), rng.uniform(*elevation)
        center = np.array([target[0] + r * np.cos(az), target[1] + r * np.sin(az), z])
        R = look_at_rotation(center, target + np.array([0.0, 0.0, rng.uniform(-0.1, 0.1)]))
        K = pinhole_intrinsics(width, height, rng.uniform(*hfov_deg))
        K[:2, 2] += rng.uniform(-2, 2, 2)
        K[1, 1] *= rng.uniform(0.995, 1.005)
        dist = np.zeros(5)
        if distortion:
            dist = np.array([rng.uniform(-0.15, -0.05), rng.uniform(0.0, 0.05), rng.uniform(-1e-3, 1e-3),
                             rng.uniform(-1e-3, 1e-3), 0.0])
        cams[f"cam{i}"] = Camera(f"cam{i}", K, dist, R, -R @ center, width, height)
    return cams


def load_motion(config: SceneConfig, body_model):
    """The Motion of a config: BVH files (one person each) or a procedural motion."""
    is_bvh = [m.lower().endswith(".bvh") for m in config.motion]
    if any(is_bvh) and not all(is_bvh):
        raise SynthError(f"SceneConfig.motion mixes BVH files and names: {config.motion}")
    for m, bvh in zip(config.motion, is_bvh):
        if bvh and not Path(m).is_file():
            raise SynthError(f"motion file {m} not found")
    if all(is_bvh):
        from avatarpose_core.synth.motion import load_bvh_motion
        return load_bvh_motion([Path(m) for m in config.motion], fps=config.fps, frames=config.frames,
                               start=config.start, seed=config.seed, body_model=body_model)
    if len(config.motion) != 1:
        raise SynthError(f"SceneConfig.motion: give BVH files or one procedural name, got {config.motion}")
    from avatarpose_core.synth.motion import procedural_motion
    return procedural_motion(config.motion[0], people=config.people, frames=config.frames, fps=config.fps,
                             seed=config.seed, body_model=body_model, group=config.group)


@dataclass(frozen=True)
class PosedPerson:
    """One person over all frames, posed by the body model (numpy float64).

    Attributes: vertices (T, V, 3), joints (T, 24, 3), keypoints (T, J, 3) world; canonical (V, 3) rest
    vertices; region (F,) clothing regions; appearance; offsets (V,) outward clothing offsets (metres),
    None for the bare body.
    """

    vertices: np.ndarray
    joints: np.ndarray
    keypoints: np.ndarray
    canonical: np.ndarray
    region: np.ndarray
    appearance: PersonAppearance
    offsets: np.ndarray | None = None


def pose_people(motion, frames: int, body_model, skeleton: str, appearances: list[PersonAppearance],
                clothing: float = 0.0) -> list[PosedPerson]:
    """Run the body model over the first `frames` frames of every person (one batch per person), and
    dress each in their own loose clothes of amplitude `clothing` (metres; 0: none)."""
    dtype, device = body_model.lbs_weights.dtype, body_model.lbs_weights.device  # CPU or CUDA
    faces = body_model.faces.cpu().numpy()
    lbs_weights = body_model.lbs_weights.detach().cpu().numpy()
    out_people = []
    with torch.no_grad():
        for person, look in zip(motion.people, appearances):
            args = [torch.tensor(np.array(a[:frames]), dtype=dtype, device=device) for a in
                    (np.broadcast_to(person.betas, (frames, 10)), person.global_orient, person.body_pose,
                     person.transl)]
            out = body_model(*args)
            kp = body_model.keypoints(out.vertices, out.joints, skeleton)
            zero = torch.zeros(1, 3, dtype=dtype, device=device)
            rest = body_model(args[0][:1], zero, torch.zeros(1, 69, dtype=dtype, device=device), zero)
            rest_v, rest_j = rest.vertices[0].cpu().numpy(), rest.joints[0].cpu().numpy()
            offsets = None
            if clothing > 0:
                style = sample_style(np.random.default_rng([look.seed, CLOTHING_STREAM]), look.short_sleeves)
                offsets = clothing_offsets(clothing, style, lbs_weights, faces, rest_v.astype(np.float64),
                                           rest_j.astype(np.float64))
            out_people.append(PosedPerson(
                out.vertices.cpu().numpy().astype(np.float64), out.joints.cpu().numpy().astype(np.float64),
                kp.cpu().numpy().astype(np.float64), rest_v.astype(np.float64),
                face_regions(lbs_weights, faces, rest_v, rest_j, look.short_sleeves), look, offsets))
    return out_people


def person_mesh(person: PosedPerson, t: int, faces: np.ndarray, subdivision: Subdivision | None = None
                ) -> PersonMesh:
    """What the cameras see of one person in frame t: the posed body, refined by `subdivision` (of
    `faces`) when given, then pushed out along its posed normals by the person's clothing offsets."""
    vertices, canonical, region, offsets = person.vertices[t], person.canonical, person.region, person.offsets
    normals = vertex_normals(vertices, faces)
    if subdivision is not None:
        vertices, canonical, normals = (subdivision.vertex_values(a) for a in (vertices, canonical, normals))
        normals = normals / np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-12)
        offsets = None if offsets is None else subdivision.vertex_values(offsets)
        faces, region = subdivision.faces, region[subdivision.parent]
    if offsets is not None:
        vertices = dress(vertices, faces, offsets, normals)
        normals = vertex_normals(vertices, faces)
    return PersonMesh(vertices, faces, canonical, region, person.appearance, normals)


def make_scene(config: SceneConfig, *, body_model=None, motion=None, cameras: dict[str, Camera] | None = None,
               progress: bool = False) -> SynthCapture:
    """Render a synthetic capture (see the module docstring).

    Args:
        config: what to make.
        body_model: a BodyModel (default: the bundled open model).
        motion: a Motion to use instead of the one named in `config` (its first `frames` frames; resampled
            to `config.fps` if it has another rate).
        cameras: cameras to render with instead of the config's ring (e.g. a real rig's calibration).
        progress: show a tqdm bar over frames.
    """
    config.validate()
    if body_model is None:
        from avatarpose_core.body import load_body_model
        body_model = load_body_model()
    if motion is None:
        motion = load_motion(config, body_model)
    if abs(motion.fps - config.fps) > 1e-9:
        motion = motion.resample(config.fps)
    if motion.num_frames < config.frames:
        raise SynthError(f"motion {motion.name!r} has {motion.num_frames} frames at {config.fps:g} fps, "
                         f"{config.frames} asked")
    T = config.frames
    rng = np.random.default_rng(config.seed)
    faces = body_model.faces.cpu().numpy().astype(np.int64)
    people = pose_people(motion, T, body_model, config.skeleton, sample_appearances(len(motion.people), rng),
                         config.clothing)
    subdivision = midpoint_subdivision(faces, body_model.lbs_weights.shape[0]) if config.subdivide else None

    # Cameras and room around the people.
    centre = np.concatenate([p.joints[:, 0] for p in people]).mean(axis=0)
    target = np.array([centre[0], centre[1], 1.0])
    ring = studio_ring(config.cameras, target, config.width, config.height, rng, distortion=config.distortion)
    cameras = ring if cameras is None else dict(cameras)
    room = make_room(seed=config.seed)
    room = Room(room.vertices + [centre[0], centre[1], 0.0], room.faces, room.material, room.normals, room.seed)
    lighting = Lighting()
    backgrounds = {name: render_background(cam, room, lighting) for name, cam in cameras.items()}

    capture = SynthCapture(config, motion.name, cameras, [], [], [], [], [], [], config.skeleton)
    phantoms = plan_phantoms(config.noise, T, len(cameras), len(people),
                             np.random.default_rng([config.seed, CLUTTER_STREAM]))
    model_id = getattr(body_model, "model_id", "")
    for t in tqdm(range(T), desc="synth frames", disable=not progress, unit="frame"):
        stamp = BASE_STAMP_NS + int(round(t * 1e9 / config.fps))
        meshes = [person_mesh(p, t, faces, subdivision) for p in people]
        keypoints = np.stack([p.keypoints[t] for p in people])
        views, instance, depth, owners = {}, {}, {}, {}
        for c, (name, cam) in enumerate(cameras.items()):
            view_rng = np.random.default_rng([config.seed, t, c])
            render = render_view(cam, backgrounds[name], meshes, lighting, noise_sigma=config.image_noise,
                                 rng=view_rng)
            mask = render.union_mask
            if config.mask_errors:
                mask = degrade_mask(mask, view_rng, MaskErrors())
            found = detect(cam, keypoints, render, config.skeleton, config.noise, view_rng)
            if phantoms:
                found += phantom_detections(phantoms, t, c, cam, keypoints, config.skeleton, config.noise,
                                            np.random.default_rng([config.seed, t, c, CLUTTER_STREAM]))
            found = [found[i] for i in view_rng.permutation(len(found))]  # a detector lists people in no order
            owners[name] = [kp.person_id for kp in found]
            detections = [PersonKeypoints2D(kp.points, kp.scores, kp.skeleton) for kp in found]  # identity unknown
            views[name] = ViewFrame(cam, render.image, mask.astype(np.uint8) * np.uint8(255), detections)
            instance[name], depth[name] = render.instance, render.depth
        capture.frames.append(MultiViewFrame(t, stamp, views))
        capture.ground_truth.append(PeopleFrame(t, stamp, [
            PersonPose(k, m.betas, m.global_orient[t], m.body_pose[t], m.transl[t], p.joints[t], "smpl24", 1.0,
                       model_id) for k, (m, p) in enumerate(zip(motion.people, people))]))
        capture.gt_keypoints.append(keypoints)
        capture.instance.append(instance)
        capture.depth.append(depth)
        capture.detection_owner.append(owners)
    return capture
