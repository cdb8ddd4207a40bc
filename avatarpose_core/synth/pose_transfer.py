"""Rotation transfer from a BVH skeleton onto SMPL's 24 joints, as pure batched numpy functions.

The two skeletons have different rest poses (the BVH's offsets pose vs the body model's zero pose) and
different joint placements. For each SMPL joint j we take the global frame G_b(t) of one BVH joint b and
a rest correction C_j, the rotation that carries SMPL's rest bone directions below j onto the BVH's rest
bone directions below b. Then R_j(t) = G_b(t) C_j makes SMPL's bones point where the BVH bones point
while the twist follows the BVH frame; a final swing (one child) or Kabsch fit (several children)
absorbs what intermediate BVH joints (e.g. Neck between Spine1 and Neck1) added. Both skeletons are
expressed in the BVH's axes, which for CMU-style takes equal SMPL's canonical axes (Y up, facing +Z,
left +x); `BVH_TO_WORLD` then turns Y up into the contract's Z up.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# Rotation of +90 deg about X: BVH / SMPL-canonical Y up -> world Z up (facing +Z becomes facing -Y).
BVH_TO_WORLD = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])


@dataclass(frozen=True)
class JointSource:
    """Where SMPL joint `smpl` takes its rotation from.

    Attributes:
        smpl: SMPL joint index.
        bvh: BVH joint whose global frame drives it.
        children: (SMPL child joint, BVH joint) pairs whose bones define the rest correction.
    """

    smpl: int
    bvh: str
    children: tuple[tuple[int, str], ...] = ()


@dataclass(frozen=True)
class TargetBone:
    """A bone of the length-normalised target skeleton: SMPL joint `smpl` hangs off `smpl_parent`
    (-1: the hip midpoint) along the direction from BVH joint `bvh_parent` to `bvh`."""

    smpl: int
    smpl_parent: int
    bvh: str
    bvh_parent: str


# CMU naming (B. Hahne's BVH conversion of the CMU database).
CMU_SOURCES: tuple[JointSource, ...] = (
    JointSource(0, "Hips", ((1, "LeftUpLeg"), (2, "RightUpLeg"), (3, "Spine"))),
    JointSource(1, "LeftUpLeg", ((4, "LeftLeg"),)),
    JointSource(2, "RightUpLeg", ((5, "RightLeg"),)),
    JointSource(3, "LowerBack", ((6, "Spine"),)),
    JointSource(4, "LeftLeg", ((7, "LeftFoot"),)),
    JointSource(5, "RightLeg", ((8, "RightFoot"),)),
    JointSource(6, "Spine", ((9, "Spine1"),)),
    JointSource(7, "LeftFoot", ((10, "LeftToeBase"),)),
    JointSource(8, "RightFoot", ((11, "RightToeBase"),)),
    JointSource(9, "Spine1", ((12, "Neck1"),)),
    JointSource(10, "LeftToeBase"),
    JointSource(11, "RightToeBase"),
    JointSource(12, "Neck1", ((15, "Head"),)),
    JointSource(13, "LeftShoulder", ((16, "LeftArm"),)),
    JointSource(14, "RightShoulder", ((17, "RightArm"),)),
    JointSource(15, "Head"),
    JointSource(16, "LeftArm", ((18, "LeftForeArm"),)),
    JointSource(17, "RightArm", ((19, "RightForeArm"),)),
    JointSource(18, "LeftForeArm", ((20, "LeftHand"),)),
    JointSource(19, "RightForeArm", ((21, "RightHand"),)),
    JointSource(20, "LeftHand", ((22, "LeftHandIndex1"),)),
    JointSource(21, "RightHand", ((23, "RightHandIndex1"),)),
    JointSource(22, "LeftFingerBase"),
    JointSource(23, "RightFingerBase"),
)

# The 17 joints the two skeletons share well (the hands are left out: the conversion made them short).
CMU_TARGET_BONES: tuple[TargetBone, ...] = (
    TargetBone(1, -1, "LeftUpLeg", ""), TargetBone(2, -1, "RightUpLeg", ""),
    TargetBone(4, 1, "LeftLeg", "LeftUpLeg"), TargetBone(5, 2, "RightLeg", "RightUpLeg"),
    TargetBone(7, 4, "LeftFoot", "LeftLeg"), TargetBone(8, 5, "RightFoot", "RightLeg"),
    TargetBone(10, 7, "LeftToeBase", "LeftFoot"), TargetBone(11, 8, "RightToeBase", "RightFoot"),
    TargetBone(12, -1, "Neck1", ""), TargetBone(15, 12, "Head", "Neck1"),
    TargetBone(16, 12, "LeftArm", "Neck1"), TargetBone(17, 12, "RightArm", "Neck1"),
    TargetBone(18, 16, "LeftForeArm", "LeftArm"), TargetBone(19, 17, "RightForeArm", "RightArm"),
    TargetBone(20, 18, "LeftHand", "LeftForeArm"), TargetBone(21, 19, "RightHand", "RightForeArm"),
)
CMU_HIPS = ("LeftUpLeg", "RightUpLeg")
TARGET_JOINTS = tuple(b.smpl for b in CMU_TARGET_BONES)


def rotation_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Smallest rotations (..., 3, 3) taking directions a (..., 3) onto directions b (..., 3)."""
    a = a / np.linalg.norm(a, axis=-1, keepdims=True)
    b = b / np.linalg.norm(b, axis=-1, keepdims=True)
    v = np.cross(a, b)
    c = np.sum(a * b, axis=-1)
    vx = np.zeros(a.shape[:-1] + (3, 3))
    vx[..., 0, 1], vx[..., 0, 2], vx[..., 1, 2] = -v[..., 2], v[..., 1], -v[..., 0]
    vx = vx - np.swapaxes(vx, -1, -2)
    eye = np.broadcast_to(np.eye(3), vx.shape)
    scale = 1.0 / np.maximum(1.0 + c, 1e-9)
    rot = eye + vx + vx @ vx * scale[..., None, None]
    # opposite directions: half turn about any axis perpendicular to a
    flip = c < -1.0 + 1e-9
    if np.any(flip):
        axis = np.cross(a[flip], np.array([1.0, 0.0, 0.0]))
        weak = np.linalg.norm(axis, axis=-1) < 1e-6
        axis[weak] = np.cross(a[flip][weak], np.array([0.0, 1.0, 0.0]))
        axis /= np.linalg.norm(axis, axis=-1, keepdims=True)
        rot[flip] = 2.0 * axis[..., :, None] * axis[..., None, :] - np.eye(3)
    return rot


def kabsch(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Rotations (..., 3, 3) best mapping vector sets a (..., N, 3) onto b (..., N, 3) (least squares)."""
    h = np.swapaxes(a, -1, -2) @ b
    u, _, vt = np.linalg.svd(h)
    d = np.sign(np.linalg.det(np.swapaxes(vt, -1, -2) @ np.swapaxes(u, -1, -2)))
    fix = np.broadcast_to(np.eye(3), h.shape).copy()
    fix[..., 2, 2] = d
    return np.swapaxes(vt, -1, -2) @ fix @ np.swapaxes(u, -1, -2)


def _align(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Rotations mapping bone vectors a (..., N, 3) onto b (..., N, 3): swing for N=1, Kabsch for more."""
    if a.shape[-2] == 1:
        return rotation_between(a[..., 0, :], b[..., 0, :])
    unit = lambda x: x / np.maximum(np.linalg.norm(x, axis=-1, keepdims=True), 1e-9)  # noqa: E731
    return kabsch(unit(a), unit(b))


def transfer_global_rotations(bvh_rotations: np.ndarray, bvh_positions: np.ndarray, bvh_rest: np.ndarray,
                              bvh_names: tuple[str, ...], smpl_rest: np.ndarray,
                              sources: tuple[JointSource, ...] = CMU_SOURCES) -> np.ndarray:
    """SMPL global joint rotations (T, 24, 3, 3) reproducing the BVH bone directions.

    Args:
        bvh_rotations: BVH global joint rotations (T, J, 3, 3); bvh_positions: (T, J, 3).
        bvh_rest: BVH joint positions (J, 3) with all channels zero.
        bvh_names: BVH joint names (J,).
        smpl_rest: SMPL rest joints (24, 3) of the person's betas, in the same (canonical) axes.
    """
    index = {name: i for i, name in enumerate(bvh_names)}
    T = bvh_rotations.shape[0]
    out = np.empty((T, 24, 3, 3))
    for src in sources:
        b = index[src.bvh]
        g = bvh_rotations[:, b]
        if not src.children:
            out[:, src.smpl] = g
            continue
        smpl_vec = np.stack([smpl_rest[c] - smpl_rest[src.smpl] for c, _ in src.children])
        rest_vec = np.stack([bvh_rest[index[t]] - bvh_rest[b] for _, t in src.children])
        correction = _align(smpl_vec, rest_vec)
        rot = g @ correction
        now_vec = np.stack([bvh_positions[:, index[t]] - bvh_positions[:, b] for _, t in src.children], axis=1)
        moved = np.einsum("tab,nb->tna", rot, smpl_vec)
        out[:, src.smpl] = _align(moved, now_vec) @ rot
    return out


def local_rotations(global_rotations: np.ndarray, parents: np.ndarray) -> np.ndarray:
    """Parent-relative rotations (T, 24, 3, 3) from global ones (T, 24, 3, 3); the root keeps its own."""
    local = global_rotations.copy()
    for j, parent in enumerate(parents):
        if parent >= 0:
            local[:, j] = np.swapaxes(global_rotations[:, parent], -1, -2) @ global_rotations[:, j]
    return local


def normalised_targets(bvh_positions: np.ndarray, bvh_names: tuple[str, ...], smpl_rest: np.ndarray,
                       hip_centre: np.ndarray, bones: tuple[TargetBone, ...] = CMU_TARGET_BONES,
                       hips: tuple[str, str] = CMU_HIPS) -> np.ndarray:
    """The BVH pose rebuilt with SMPL's bone lengths (T, 24, 3); joints without a target are NaN.

    Every target bone keeps the BVH direction and takes the SMPL rest length; the tree hangs off the
    hip midpoint, placed at `hip_centre` (T, 3). This is what "joint error after bone-length
    normalisation" is measured against: it removes the proportions the two skeletons do not share.
    """
    index = {name: i for i, name in enumerate(bvh_names)}
    T = bvh_positions.shape[0]
    out = np.full((T, 24, 3), np.nan)
    smpl_mid = 0.5 * (smpl_rest[1] + smpl_rest[2])
    bvh_mid = 0.5 * (bvh_positions[:, index[hips[0]]] + bvh_positions[:, index[hips[1]]])
    for bone in bones:
        start_bvh = bvh_mid if bone.smpl_parent < 0 else bvh_positions[:, index[bone.bvh_parent]]
        start = hip_centre if bone.smpl_parent < 0 else out[:, bone.smpl_parent]
        start_smpl = smpl_mid if bone.smpl_parent < 0 else smpl_rest[bone.smpl_parent]
        direction = bvh_positions[:, index[bone.bvh]] - start_bvh
        direction /= np.maximum(np.linalg.norm(direction, axis=-1, keepdims=True), 1e-9)
        out[:, bone.smpl] = start + np.linalg.norm(smpl_rest[bone.smpl] - start_smpl) * direction
    return out
