"""Explicit SMPL poses and body measures the procedural motions are built from.

Rotations are axis-angle in SMPL's canonical frame (Y up, facing +Z, left +x); at rest the arms point
along +-x, so "arm down" is a turn about z and "arm forward" a turn about y.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from .pose_transfer import BVH_TO_WORLD

TORSO_JOINTS = (3, 6, 9)


def _rv(axis: str, degrees: float) -> np.ndarray:
    return Rotation.from_euler(axis, degrees, degrees=True).as_rotvec()


def standing_pose(rng: np.random.Generator) -> np.ndarray:
    """A relaxed standing pose (24, 3): arms down, elbows and knees a little bent (canonical frame)."""
    pose = np.zeros((24, 3))
    pose[16] = _rv("z", -72 + rng.normal(0, 3))  # left arm down (it points +x at rest)
    pose[17] = _rv("z", 72 + rng.normal(0, 3))
    pose[18], pose[19] = _rv("y", -12), _rv("y", 12)  # forearms slightly forward
    pose[1], pose[2] = _rv("x", -4), _rv("x", -4)
    pose[4], pose[5] = _rv("x", 6), _rv("x", 6)
    return pose


def walking_pose(phase: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Walking poses (T, 24, 3) at gait phase (T,) radians: hips swing, knees bend, arms swing opposite."""
    base = standing_pose(rng)
    poses = np.repeat(base[None], len(phase), axis=0)
    s = np.sin(phase)
    for t in range(len(phase)):
        poses[t, 1], poses[t, 2] = _rv("x", -22 * s[t]), _rv("x", 22 * s[t])
        poses[t, 4], poses[t, 5] = _rv("x", 25 * max(s[t], 0) + 5), _rv("x", 25 * max(-s[t], 0) + 5)
        poses[t, 16] = (Rotation.from_rotvec(base[16]) * Rotation.from_euler("y", 15 * s[t], degrees=True)).as_rotvec()
        poses[t, 17] = (Rotation.from_rotvec(base[17]) * Rotation.from_euler("y", 15 * s[t], degrees=True)).as_rotvec()
    return poses


def global_orient(heading: float) -> np.ndarray:
    """Axis-angle canonical -> world for a person facing world direction (cos h, sin h, 0)."""
    # canonical faces +Z; BVH_TO_WORLD turns it to -Y; then a turn about world Z
    return (Rotation.from_euler("z", heading + np.pi / 2) * Rotation.from_matrix(BVH_TO_WORLD)).as_rotvec()


@dataclass(frozen=True)
class Torso:
    """Half-sizes of a person's torso at two heights (canonical rest, metres from the pelvis joint
    along the facing axis): front/back depth and half-width at chest (spine3) and waist (spine1)."""

    chest_front: float
    chest_back: float
    chest_half_width: float
    waist_front: float
    waist_back: float
    waist_half_width: float


def measure_torso(rest_vertices: np.ndarray, rest_joints: np.ndarray, lbs_weights: np.ndarray) -> Torso:
    """Torso sizes from a shaped rest mesh (V, 3), its joints (24, 3) and skinning weights (V, 24)."""
    torso = np.isin(lbs_weights.argmax(1), TORSO_JOINTS + (0,))
    sizes = []
    for joint in (9, 3):
        band = torso & (np.abs(rest_vertices[:, 1] - rest_joints[joint, 1]) < 0.04)
        v = rest_vertices[band] - rest_joints[0]
        sizes += [v[:, 2].max(), -v[:, 2].min(), np.abs(v[:, 0]).max()]
    return Torso(*map(float, sizes))


def body_ellipsoids(t: Torso, joints: np.ndarray, left: np.ndarray, back: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Ellipsoids bounding a person's torso and head: centres (K, 3), axes (K, 3, 3) rows left/back/up,
    radii (K, 3), from the measured torso sizes and the posed joints (24, 3)."""
    up = np.array([0.0, 0.0, 1.0])
    rows = []
    for joint, (front, rear, half_width, height) in (
            (0, (t.waist_front, t.waist_back, t.waist_half_width, 0.10)),
            (3, (t.waist_front, t.waist_back, t.waist_half_width, 0.10)),
            (6, (t.chest_front, t.chest_back, t.chest_half_width, 0.10)),
            (9, (t.chest_front, t.chest_back, t.chest_half_width, 0.10)),
            (15, (0.10, 0.10, 0.085, 0.13))):
        centre = joints[joint] + back * (rear - front) / 2
        rows.append((centre, (half_width, (front + rear) / 2, height)))
    centres = np.stack([r[0] for r in rows])
    radii = np.array([r[1] for r in rows])
    axes = np.repeat(np.stack([left, back, up])[None], len(rows), axis=0)
    return centres, axes, radii


def reaching_start(key: np.ndarray, targets: dict) -> np.ndarray:
    """The key poses with every arm that has a target spread wide and forward, elbow a little bent:
    from there the IK wraps arms round the partner from outside instead of through them."""
    start = key.copy()
    for person, joint in targets:
        sign = 1.0 if joint in (16, 18, 20) else -1.0  # left arm: +x at rest
        start[person, 16 if sign > 0 else 17] = (Rotation.from_euler("y", -sign * 45, degrees=True)
                                                 * Rotation.from_euler("z", -sign * 25, degrees=True)).as_rotvec()
        start[person, 18 if sign > 0 else 19] = _rv("y", -sign * 30)
    return start


def sway(key: np.ndarray, phase: np.ndarray, amplitude_deg: float, offset: float) -> np.ndarray:
    """Poses (T, 24, 3): the key pose with spine and head swaying gently at `phase` (T,)."""
    poses = np.repeat(key[None], len(phase), axis=0)
    for t, ph in enumerate(phase):
        for joint, axis, gain in ((6, "z", 1.0), (9, "z", 0.5), (15, "y", 1.5)):
            r = Rotation.from_rotvec(key[joint]) * Rotation.from_euler(axis, gain * amplitude_deg
                                                                        * np.sin(ph + offset), degrees=True)
            poses[t, joint] = r.as_rotvec()
    return poses
