"""One person's avatar: canonical field + occupancy grid + deformer, queried at world points.

This is the unit the trainer learns and a later window warm-starts (`state_dict` holds the field and the
grid). `query` is differentiable w.r.t. the field and, through the `PosedBody`, w.r.t. the pose.
"""
from __future__ import annotations

from dataclasses import dataclass, field as dc_field

import torch
from torch import nn

from avatarpose_core.avatar.deformer import (DeformerConfig, InverseLBSDeformer, PosedBody, SkinnedBody,
                                             apply_affine, canonical_vertices)
from avatarpose_core.avatar.field import CanonicalField, FieldConfig
from avatarpose_core.avatar.occupancy import OccupancyConfig, OccupancyGrid


@dataclass(frozen=True)
class AvatarConfig:
    """The parts of one avatar."""

    field: FieldConfig = dc_field(default_factory=FieldConfig)
    deformer: DeformerConfig = dc_field(default_factory=DeformerConfig)
    occupancy: OccupancyConfig = dc_field(default_factory=OccupancyConfig)


class PersonAvatar(nn.Module):
    """A person's canonical field with its occupancy grid (root frame) and inverse-LBS deformer."""

    def __init__(self, field_module: nn.Module, occupancy: OccupancyGrid,
                 deformer: InverseLBSDeformer):
        super().__init__()
        self.field = field_module
        self.occupancy = occupancy
        self.deformer = deformer

    @classmethod
    def create(cls, body_model: SkinnedBody, betas: torch.Tensor, config: AvatarConfig = AvatarConfig(),
               generator: torch.Generator | None = None) -> "PersonAvatar":
        """A fresh avatar for the shape `betas` (K,): field cube from the canonical body, grid centred on
        the rest body (the root frame is SMPL's rest frame carried by the pelvis)."""
        with torch.no_grad():
            betas = betas.reshape(1, -1).float()
            canon = canonical_vertices(body_model, betas, config.deformer.hip_angle)[0]
            joints = body_model.lbs_weights.shape[1]
            zeros = betas.new_zeros(1, 3)
            rest = body_model(betas=betas, global_orient=zeros, body_pose=betas.new_zeros(1, 3 * (joints - 1)),
                              transl=zeros).vertices[0]
        field_module = CanonicalField(config.field, canon, generator=generator)
        grid = OccupancyGrid(0.5 * (rest.amin(0) + rest.amax(0)), config.occupancy)
        return cls(field_module, grid, InverseLBSDeformer(config.deformer))

    def init_occupancy(self, bodies: list[PosedBody], per_frame: bool = False) -> None:
        """Add the cells near these posed bodies (one per frame of a window) to the grid; with
        `per_frame`, also store each body's own near cells on it (for fixed poses)."""
        roots = [apply_affine(b.root_from_world, b.vertices.detach()) for b in bodies]
        self.occupancy.init_from_bodies(roots)
        if per_frame:
            for body, root in zip(bodies, roots):
                body.near_cells = self.occupancy.near_cells(root)

    def query(self, points: torch.Tensor, body: PosedBody, skip_empty: bool = True,
              with_color: bool = True) -> tuple[torch.Tensor, torch.Tensor | None, torch.Tensor]:
        """Density and colour at world points of this person posed as `body`.

        Args:
            points: (N, 3) world points.
            body: the posed body.
            skip_empty: drop points in empty occupancy cells before deforming.
            with_color: also evaluate the colour MLP.
        Returns:
            sigma (M,) raw density, rgb (M, 3) or None, keep (M,) long indices into points; the other
            N - M points have zero density (empty cell or too far from the body).
        """
        keep = torch.arange(points.shape[0], device=points.device)
        if skip_empty:
            occupied = self.occupancy.is_occupied(apply_affine(body.root_from_world, points.detach()), body.near_cells)
            keep = keep[occupied]
        canonical, valid = self.deformer(points[keep], body)
        keep = keep[valid]
        if with_color:
            sigma, rgb = self.field(canonical)
            return sigma, rgb, keep
        return self.field.density(canonical), None, keep

    @torch.no_grad()
    def update_occupancy(self, bodies: list[PosedBody], generator: torch.Generator | None = None,
                         chunk: int = 65536) -> None:
        """Refresh the grid: per support cell, the max density over these frames at a jittered point."""
        grid = self.occupancy
        points_root, flat = grid.support_points(generator)
        best = torch.zeros(points_root.shape[0], device=points_root.device)
        for body in bodies:
            root_to_world = torch.linalg.inv(torch.cat([body.root_from_world,
                                                        body.root_from_world.new_tensor([[0, 0, 0, 1]])]))[:3]
            world = apply_affine(root_to_world, points_root)
            for start in range(0, world.shape[0], chunk):
                sigma, _, keep = self.query(world[start:start + chunk], body, skip_empty=False, with_color=False)
                idx = keep + start
                best[idx] = torch.maximum(best[idx], sigma.clamp_min(0.0))
        sigma_grid = torch.zeros(grid.config.resolution ** 3, device=best.device)
        sigma_grid[flat] = best
        grid.update(sigma_grid)
