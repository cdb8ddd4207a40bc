"""Layered volume rendering of several avatars (ST-NeRF / AvatarPose): each person is ray-marched in its
own bounds, the samples of all people are merged, sorted by depth and composited together.

`LayeredRenderer.render(origins, directions, avatars, bodies)` is differentiable w.r.t. the fields and,
through the `PosedBody` objects (`deformer.pose_bodies`), w.r.t. every person's pose parameters: this is
the entry point of pose refinement. Samples skipped (empty cell, too far from the body) have zero
density, so they are dropped before compositing without changing the result.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

import logging

import torch

from avatarpose_core.avatar.compositing import (composite_rays, composite_weights, person_opacity, sort_samples,
                                                transmittance)
from avatarpose_core.avatar.deformer import PosedBody, apply_affine
from avatarpose_core.avatar.errors import AvatarError
from avatarpose_core.avatar.person import PersonAvatar
from avatarpose_core.avatar.sampler import SamplerConfig, body_bounds, ray_aabb, stratified_samples

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class RendererConfig:
    """Sampling, background colour (RGB in [0, 1]); `skip_empty` uses the occupancy grids; `two_pass`
    first evaluates densities without gradient and keeps only samples with density > 0 and
    transmittance > `min_transmittance` for the full (colour, gradient) evaluation."""

    sampler: SamplerConfig = field(default_factory=SamplerConfig)
    background: tuple[float, float, float] = (0.0, 0.0, 0.0)
    skip_empty: bool = True
    two_pass: bool = True
    min_transmittance: float = 1e-4


@dataclass
class RenderSamples:
    """The non-empty samples behind a render (what the collision and hard-surface losses need):
    points (S, 3) world, person (S,) long, ray_index (S,) long, t (S,), sigma (S,) raw, weights (S,)."""

    points: torch.Tensor
    person: torch.Tensor
    ray_index: torch.Tensor
    t: torch.Tensor
    sigma: torch.Tensor
    weights: torch.Tensor


@dataclass
class RenderOutput:
    """Per ray: rgb (R, 3), opacity (R,), person_opacity (R, P), depth (R,); and the samples."""

    rgb: torch.Tensor
    opacity: torch.Tensor
    person_opacity: torch.Tensor
    depth: torch.Tensor
    samples: RenderSamples


class LayeredRenderer:
    """Renders rays through several posed avatars (see the module docstring)."""

    def __init__(self, config: RendererConfig = RendererConfig()):
        self.config = config

    def render(self, origins: torch.Tensor, directions: torch.Tensor, avatars: Sequence[PersonAvatar],
               bodies: Sequence[PosedBody], background: torch.Tensor | None = None, jitter: bool = False,
               generator: torch.Generator | None = None) -> RenderOutput:
        """Composite all people along each ray.

        Args:
            origins, directions: (R, 3) world rays (directions unit).
            avatars: P avatars; bodies: their P posed bodies (same order).
            background: (3,) or (R, 3) colour; None uses the config's.
            jitter: stratified jitter of the samples (training) instead of interval centres.
        Returns:
            RenderOutput.
        """
        if len(avatars) != len(bodies):
            raise AvatarError(f"render: {len(avatars)} avatars but {len(bodies)} posed bodies")
        num_rays = origins.shape[0]
        if background is None:
            background = origins.new_tensor(self.config.background)
        cfg = self.config
        # 1. Per person: samples in its box, empty cells skipped, nearest-vertex lookup (no gradient).
        people = []
        for avatar, body in zip(avatars, bodies):
            lo, hi = body_bounds(body.vertices, cfg.sampler.margin)
            samples = stratified_samples(origins, directions, *ray_aabb(origins, directions, lo, hi), cfg.sampler,
                                         generator, jitter)
            if cfg.skip_empty:
                samples = samples.select(avatar.occupancy.is_occupied(
                    apply_affine(body.root_from_world, samples.points), body.near_cells))
            found = avatar.deformer.lookup(samples.points, body)
            people.append((samples.select(found.keep), found))
        ray_index = torch.cat([s.ray_index for s, _ in people])
        t = torch.cat([s.t for s, _ in people])
        person = torch.cat([torch.full_like(s.ray_index, p) for p, (s, _) in enumerate(people)])
        local = torch.cat([torch.arange(s.t.numel(), device=t.device) for s, _ in people])
        order = sort_samples(ray_index, t)
        # 2. Density-only pass without gradient: drop samples that cannot contribute (zero density, or
        #    behind an opaque layer); their gradients vanish too (relu, transmittance), so this is exact
        #    up to min_transmittance.
        if cfg.two_pass and order.numel() > 0:
            with torch.no_grad():
                sigma0 = torch.cat([avatar.field.density(avatar.deformer.transform(s.points, body, found))
                                    if s.t.numel() else s.t for avatar, body, (s, found) in
                                    zip(avatars, bodies, people)])[order]
                delta0 = torch.cat([s.delta for s, _ in people])[order]
                T0 = transmittance(sigma0, delta0, ray_index[order])
                order = order[(sigma0 > 0) & (T0 > cfg.min_transmittance)]
        ray_index, t, person, local = ray_index[order], t[order], person[order], local[order]
        logger.debug("render: %d rays, %d samples after skipping, %d evaluated", num_rays,
                     sum(s.t.numel() for s, _ in people), order.numel())
        # 3. Full field with gradients on the survivors, person by person, back in depth order.
        values, positions = [], []
        for p, (avatar, body, (s, found)) in enumerate(zip(avatars, bodies, people)):
            pos = torch.nonzero(person == p, as_tuple=True)[0]
            if pos.numel() == 0:
                continue
            rows = local[pos]
            sigma_p, rgb_p = avatar.field(avatar.deformer.transform(s.points[rows], body, found.select(rows)))
            values.append(torch.cat([sigma_p[:, None], rgb_p, s.points[rows], s.delta[rows, None]], 1))
            positions.append(pos)
        if values:
            packed = torch.cat(values)[torch.argsort(torch.cat(positions))]
        else:
            packed = origins.new_zeros((0, 8))
        sigma, rgb, points, delta = packed[:, 0], packed[:, 1:4], packed[:, 4:7], packed[:, 7]
        weights = composite_weights(sigma, delta, ray_index)
        colour, opacity, depth = composite_rays(weights, rgb, t, ray_index, num_rays, background)
        per_person = person_opacity(weights, ray_index, person, num_rays, len(avatars))
        return RenderOutput(colour, opacity, per_person, depth,
                            RenderSamples(points, person, ray_index, t, sigma, weights))

    @torch.no_grad()
    def render_image(self, origins: torch.Tensor, directions: torch.Tensor, avatars: Sequence[PersonAvatar],
                     bodies: Sequence[PosedBody], chunk: int = 16384) -> tuple[torch.Tensor, torch.Tensor]:
        """Colour (R, 3) and opacity (R,) of many rays, in chunks, without gradients."""
        colours, alphas = [], []
        for start in range(0, origins.shape[0], chunk):
            out = self.render(origins[start:start + chunk], directions[start:start + chunk], avatars, bodies)
            colours.append(out.rgb)
            alphas.append(out.opacity)
        return torch.cat(colours), torch.cat(alphas)
