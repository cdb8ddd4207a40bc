"""Inverse linear blend skinning from a person's posed (world) space to its canonical "Da-pose" space.

A posed point takes the skinning transform of its nearest posed body vertex (k = 1 as in the paper and
the release; k > 1 blends the k nearest vertices' transforms with inverse-distance weights, smoother at
joints). The search runs on detached vertices with a KD-tree (scipy cKDTree, rebuilt per posed body);
gradients flow through the transforms to global_orient, body_pose, transl and betas. Points farther than
`max_distance` from every vertex are invalid (zero density).

Canonical space is SMPL's rest frame with the legs spread (+-30 degrees at the hips), so that the legs do
not touch and their inverse skinning is unambiguous. For a vertex v with blended rest -> posed transform
P_v and rest -> canonical transform D_v, canonical_from_posed_v = D_v P_v^{-1}.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
import torch
from scipy.spatial import cKDTree

from avatarpose_core.avatar.errors import AvatarError


class SkinnedBody(Protocol):
    """What the deformer needs of a body model (`avatarpose_core.body.BodyModel` satisfies it)."""

    lbs_weights: torch.Tensor  # (V, J)

    def __call__(self, betas: torch.Tensor, global_orient: torch.Tensor, body_pose: torch.Tensor,
                 transl: torch.Tensor) -> Any: ...  # .vertices (B, V, 3), .joint_transforms (B, J, 4, 4)


@dataclass(frozen=True)
class DeformerConfig:
    """`max_distance` metres (5 cm in the release), `k` nearest vertices, canonical `hip_angle` radians,
    `search_workers` threads of the KD-tree query (1: measured fastest on a loaded 2-core machine, where
    thread hand-offs cost more than the ~30 ms query of 25k points)."""

    max_distance: float = 0.05
    k: int = 1
    hip_angle: float = math.pi / 6
    search_workers: int = 1


# --- pure maths --------------------------------------------------------------------------------------

def blend_transforms(weights: torch.Tensor, transforms: torch.Tensor) -> torch.Tensor:
    """Per-vertex blended transforms (B, V, 3, 4) from weights (V, J) and joint transforms (B, J, 4, 4)."""
    batch, joints = transforms.shape[:2]
    flat = transforms[:, :, :3, :].reshape(batch, joints, 12)
    return torch.matmul(weights.to(flat.dtype), flat).reshape(batch, -1, 3, 4)


def invert_affine(T: torch.Tensor) -> torch.Tensor:
    """Inverse (..., 3, 4) of affine maps (..., 3, 4) [M | t]: [M^-1 | -M^-1 t]."""
    M_inv = torch.linalg.inv(T[..., :3, :3])
    return torch.cat([M_inv, -(M_inv @ T[..., :3, 3:])], -1)


def compose_affine(A: torch.Tensor, B: torch.Tensor) -> torch.Tensor:
    """A o B for affine maps (..., 3, 4)."""
    return torch.cat([A[..., :3, :3] @ B[..., :3, :3], A[..., :3, :3] @ B[..., :3, 3:] + A[..., :3, 3:]], -1)


def apply_affine(T: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
    """Apply affine maps T (N, 3, 4) (or one (3, 4)) to points x (N, 3) -> (N, 3)."""
    if T.dim() == 2:
        return x @ T[:, :3].T + T[:, 3]
    return torch.einsum("nij,nj->ni", T[:, :, :3], x) + T[:, :, 3]


def da_pose(num_joints: int, hip_angle: float, batch: int = 1, dtype=torch.float32,
            device: torch.device | str = "cpu") -> torch.Tensor:
    """body_pose (batch, 3 (J - 1)) of the canonical Da-pose: left hip (joint 1) rotated +hip_angle about
    the z axis, right hip (joint 2) -hip_angle (SMPL: Y up, left is +x, so both legs spread outwards)."""
    pose = torch.zeros(batch, 3 * (num_joints - 1), dtype=dtype, device=device)
    if num_joints >= 3:
        pose[:, 2] = hip_angle
        pose[:, 5] = -hip_angle
    return pose


def nearest_vertices(tree: cKDTree, points: np.ndarray, k: int, max_distance: float,
                     workers: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """k nearest vertices of points (N, 3): indices (N, k) and distances (N, k), inf beyond max_distance.
    `workers` threads of scipy (-1: all cores)."""
    dist, idx = tree.query(points, k=k, distance_upper_bound=max_distance, workers=workers)
    if k == 1:
        dist, idx = dist[:, None], idx[:, None]
    return idx, dist


# --- posed bodies --------------------------------------------------------------------------------------

@dataclass
class PosedBody:
    """One person in one frame, ready for inverse skinning.

    Attributes:
        vertices: (V, 3) posed world vertices (may carry gradients).
        canonical_from_posed: (V, 3, 4) per-vertex inverse skinning transforms (carry gradients).
        root_from_world: (3, 4) world -> root (pelvis) frame, detached (for the occupancy grid).
        near_cells: optional (R, R, R) bool occupancy cells near this pose (fixed poses only: lets the
            renderer skip cells that only other frames of the window occupy).
    """

    vertices: torch.Tensor
    canonical_from_posed: torch.Tensor
    root_from_world: torch.Tensor
    _tree: cKDTree | None = field(default=None, repr=False)
    near_cells: torch.Tensor | None = None

    @property
    def tree(self) -> cKDTree:
        if self._tree is None:
            self._tree = cKDTree(self.vertices.detach().cpu().double().numpy())
        return self._tree

    def detached(self) -> "PosedBody":
        """The same body without autograd history (for avatar learning with fixed poses)."""
        return PosedBody(self.vertices.detach(), self.canonical_from_posed.detach(), self.root_from_world,
                         self._tree, self.near_cells)


def _check_pose_shapes(betas, global_orient, body_pose, transl, num_joints: int) -> int:
    batch = global_orient.shape[0]
    expected = {"betas": (batch, None), "global_orient": (batch, 3), "body_pose": (batch, 3 * (num_joints - 1)),
                "transl": (batch, 3)}
    for name, value in zip(expected, (betas, global_orient, body_pose, transl)):
        rows, cols = expected[name]
        if value.dim() != 2 or value.shape[0] != rows or (cols is not None and value.shape[1] != cols):
            raise AvatarError(f"pose_bodies: {name} must have shape ({rows}, {cols or 'K'}), "
                              f"got {tuple(value.shape)}")
    return batch


def canonical_vertices(body_model: SkinnedBody, betas: torch.Tensor, hip_angle: float) -> torch.Tensor:
    """Vertices (B, V, 3) of the shaped body in the canonical Da-pose (no root rotation, no translation)."""
    joints = body_model.lbs_weights.shape[1]
    b = betas.shape[0]
    zeros = betas.new_zeros(b, 3)
    out = body_model(betas=betas, global_orient=zeros, body_pose=da_pose(joints, hip_angle, b, betas.dtype,
                     betas.device), transl=zeros)
    return out.vertices


def pose_bodies(body_model: SkinnedBody, betas: torch.Tensor, global_orient: torch.Tensor,
                body_pose: torch.Tensor, transl: torch.Tensor, hip_angle: float = math.pi / 6) -> list[PosedBody]:
    """Pose a batch of people differentiably.

    Args:
        body_model: a skinned body (see `SkinnedBody`).
        betas (B, K), global_orient (B, 3), body_pose (B, 3 (J - 1)), transl (B, 3): SMPL parameters
            (any may require grad; gradients reach them through every returned tensor but root_from_world).
        hip_angle: canonical Da-pose hip spread, radians.
    Returns:
        B PosedBody objects.
    """
    weights = body_model.lbs_weights
    batch = _check_pose_shapes(betas, global_orient, body_pose, transl, weights.shape[1])
    posed = body_model(betas=betas, global_orient=global_orient, body_pose=body_pose, transl=transl)
    zeros = global_orient.new_zeros(batch, 3)
    canon = body_model(betas=betas, global_orient=zeros, transl=zeros,
                       body_pose=da_pose(weights.shape[1], hip_angle, batch, body_pose.dtype, body_pose.device))
    rest_to_posed = blend_transforms(weights, posed.joint_transforms)
    rest_to_canonical = blend_transforms(weights, canon.joint_transforms)
    canonical_from_posed = compose_affine(rest_to_canonical, invert_affine(rest_to_posed))
    root_from_world = invert_affine(posed.joint_transforms[:, 0, :3, :].detach())
    return [PosedBody(posed.vertices[i], canonical_from_posed[i], root_from_world[i]) for i in range(batch)]


# --- the deformer ---------------------------------------------------------------------------------------

class InverseLBSDeformer:
    """Maps world points to canonical points of one person (see the module docstring)."""

    def __init__(self, config: DeformerConfig = DeformerConfig()):
        if config.k < 1 or config.max_distance <= 0:
            raise AvatarError(f"DeformerConfig: k must be >= 1 and max_distance > 0, got {config}")
        self.config = config

    def lookup(self, points: torch.Tensor, body: PosedBody) -> "SkinningLookup":
        """Nearest-vertex search (no gradient) for world points (N, 3): which are valid and their vertices."""
        cfg = self.config
        idx, dist = nearest_vertices(body.tree, points.detach().cpu().double().numpy(), cfg.k, cfg.max_distance,
                                     cfg.search_workers)
        valid = np.isfinite(dist[:, 0])
        keep = torch.as_tensor(np.nonzero(valid)[0], device=points.device)
        idx, dist = idx[valid], dist[valid]
        weights = None
        if cfg.k > 1:
            finite = np.isfinite(dist)
            idx = np.where(finite, idx, idx[:, :1])
            w = np.where(finite, 1.0 / np.maximum(dist, 1e-4), 0.0)
            weights = torch.as_tensor(w / w.sum(1, keepdims=True), dtype=torch.float32, device=points.device)
        return SkinningLookup(keep, torch.as_tensor(idx, device=points.device), weights)

    @staticmethod
    def transform(points: torch.Tensor, body: PosedBody, lookup: "SkinningLookup") -> torch.Tensor:
        """Canonical positions (M, 3) of the valid points (M, 3) = points[lookup.keep], differentiable
        w.r.t. the body's transforms."""
        transforms = body.canonical_from_posed
        if lookup.weights is None:
            return apply_affine(transforms[lookup.vertex[:, 0]], points)
        blended = (lookup.weights.to(transforms.dtype)[:, :, None, None] * transforms[lookup.vertex]).sum(1)
        return apply_affine(blended, points)

    def __call__(self, points: torch.Tensor, body: PosedBody) -> tuple[torch.Tensor, torch.Tensor]:
        """Canonical positions of the valid points.

        Args:
            points: (N, 3) world points (no gradient needed through them).
            body: the posed body.
        Returns:
            canonical (M, 3) (differentiable w.r.t. the body's transforms), keep (M,) long: indices of
            the valid points (within max_distance of the body).
        """
        found = self.lookup(points, body)
        return self.transform(points[found.keep], body, found), found.keep


@dataclass
class SkinningLookup:
    """Result of the nearest-vertex search: keep (M,) indices of the valid points, vertex (M, k) their
    nearest vertices, weights (M, k) inverse-distance blend weights (None for k = 1)."""

    keep: torch.Tensor
    vertex: torch.Tensor
    weights: torch.Tensor | None

    def select(self, rows: torch.Tensor) -> "SkinningLookup":
        """The lookup of a subset (rows index into keep)."""
        return SkinningLookup(self.keep[rows], self.vertex[rows], None if self.weights is None else self.weights[rows])
