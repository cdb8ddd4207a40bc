"""Rays from calibrated cameras and stratified samples inside each person's bounds (pure functions).

Rays come from `Camera.rays`, which undistorts pixels, so distorted cameras are handled exactly. Each
person is intersected with an axis-aligned box around the posed body (world frame, `margin` padded);
samples are uniform in that interval with a step of at least `min_step` and at most `max_samples` per
ray and person, jittered within their interval in training (stratified) and at the interval centres in
evaluation. Empty-space skipping happens afterwards (`PersonAvatar.query`), on the packed samples.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from avatarpose_core.cameras import Camera


@dataclass(frozen=True)
class SamplerConfig:
    """Ray sampling per person: `min_step` metres (>= 5 mm in the release), at most `max_samples` per
    ray and person, bounds padded by `margin` metres (the deformer accepts points 5 cm off the body)."""

    min_step: float = 0.005
    max_samples: int = 256
    margin: float = 0.06


@dataclass
class RaySamples:
    """Packed samples of one person: ray_index (S,) long, t (S,), delta (S,), points (S, 3) world."""

    ray_index: torch.Tensor
    t: torch.Tensor
    delta: torch.Tensor
    points: torch.Tensor

    def select(self, keep: torch.Tensor) -> "RaySamples":
        return RaySamples(self.ray_index[keep], self.t[keep], self.delta[keep], self.points[keep])


def camera_pixel_rays(camera: Camera, pixels: np.ndarray | None = None,
                      device: torch.device | str = "cpu") -> tuple[torch.Tensor, torch.Tensor]:
    """World rays through pixel centres (undistorted), float32.

    Args:
        camera: the camera; pixels: (N, 2) integer (col, row), or None for the whole image in row-major
            order (N = H * W).
    Returns:
        origins (N, 3), directions (N, 3) unit.
    """
    if pixels is None:
        rows, cols = np.mgrid[0:camera.height, 0:camera.width]
        pixels = np.stack([cols.ravel(), rows.ravel()], 1)
    o, d = camera.rays(np.asarray(pixels, dtype=np.float64))
    return (torch.as_tensor(o, dtype=torch.float32, device=device),
            torch.as_tensor(d, dtype=torch.float32, device=device))


def ray_aabb(origins: torch.Tensor, directions: torch.Tensor, lo: torch.Tensor,
             hi: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Slab intersection of rays (R, 3) with the box [lo, hi] (3,).

    Returns:
        t_near (R,) (clamped at 0: the box may contain the origin), t_far (R,), hit (R,) bool.
    """
    inv = 1.0 / torch.where(directions.abs() < 1e-12, torch.full_like(directions, 1e-12), directions)
    t0 = (lo - origins) * inv
    t1 = (hi - origins) * inv
    t_near = torch.minimum(t0, t1).amax(-1).clamp_min(0.0)
    t_far = torch.maximum(t0, t1).amin(-1)
    return t_near, t_far, t_far > t_near


def body_bounds(vertices: torch.Tensor, margin: float) -> tuple[torch.Tensor, torch.Tensor]:
    """World AABB (lo (3,), hi (3,)) of posed vertices (V, 3), padded by `margin`; no gradient."""
    v = vertices.detach()
    return v.amin(0) - margin, v.amax(0) + margin


def stratified_samples(origins: torch.Tensor, directions: torch.Tensor, t_near: torch.Tensor,
                       t_far: torch.Tensor, hit: torch.Tensor, config: SamplerConfig,
                       generator: torch.Generator | None = None, jitter: bool = True) -> RaySamples:
    """Uniform samples in [t_near, t_far] of every hit ray, packed.

    The interval of ray r is cut into n_r = floor(len / step_r) cells (at least one), step_r = max(min_step,
    len / max_samples); each sample sits in its cell (uniformly jittered if `jitter`, else at the
    centre) and carries delta = step_r. Samples come out sorted by ray, then depth.
    """
    rays = torch.nonzero(hit, as_tuple=True)[0]
    length = (t_far[rays] - t_near[rays]).clamp_min(0.0)
    step = torch.maximum(length / config.max_samples, torch.full_like(length, config.min_step))
    count = torch.floor(length / step + 1e-4).long().clamp(1, config.max_samples)
    step = length / count
    ray_index = torch.repeat_interleave(rays, count)
    local = torch.repeat_interleave(count.cumsum(0) - count, count)
    k = torch.arange(ray_index.numel(), device=origins.device) - local
    if jitter:
        # drawn on the generator's device (a CPU generator also serves CUDA rays: same numbers on both)
        u = torch.rand(ray_index.numel(), generator=generator,
                       device=generator.device if generator is not None else origins.device).to(origins.device)
    else:
        u = torch.full((ray_index.numel(),), 0.5, device=origins.device)
    step_s = torch.repeat_interleave(step, count)
    t = torch.repeat_interleave(t_near[rays], count) + (k + u) * step_s
    points = origins[ray_index] + t[:, None] * directions[ray_index]
    return RaySamples(ray_index, t, step_s, points)
