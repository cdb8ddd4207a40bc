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

import torch

from avatarpose_core.avatar.compositing import composite_rays, composite_weights, person_opacity, sort_samples
from avatarpose_core.avatar.deformer import PosedBody
from avatarpose_core.avatar.errors import AvatarError
from avatarpose_core.avatar.person import PersonAvatar
from avatarpose_core.avatar.sampler import SamplerConfig, body_bounds, ray_aabb, stratified_samples


@dataclass(frozen=True)
class RendererConfig:
    """Sampling, background colour (RGB in [0, 1]) and the chunk of rays rendered at once."""

    sampler: SamplerConfig = field(default_factory=SamplerConfig)
    background: tuple[float, float, float] = (0.0, 0.0, 0.0)
    skip_empty: bool = True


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
        parts = []
        for person, (avatar, body) in enumerate(zip(avatars, bodies)):
            lo, hi = body_bounds(body.vertices, self.config.sampler.margin)
            t_near, t_far, hit = ray_aabb(origins, directions, lo, hi)
            samples = stratified_samples(origins, directions, t_near, t_far, hit, self.config.sampler,
                                         generator, jitter)
            sigma, rgb, keep = avatar.query(samples.points, body, skip_empty=self.config.skip_empty)
            samples = samples.select(keep)
            parts.append((samples, sigma, rgb, torch.full_like(samples.ray_index, person)))
        ray_index = torch.cat([p[0].ray_index for p in parts])
        t = torch.cat([p[0].t for p in parts])
        order = sort_samples(ray_index, t)
        ray_index, t = ray_index[order], t[order]
        delta = torch.cat([p[0].delta for p in parts])[order]
        points = torch.cat([p[0].points for p in parts])[order]
        sigma = torch.cat([p[1] for p in parts])[order]
        rgb = torch.cat([p[2] for p in parts])[order]
        person = torch.cat([p[3] for p in parts])[order]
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
