"""Volume-rendering maths over *packed* samples (pure, batched functions).

Samples of many rays (and of several people) live in one flat list, sorted by ray and, within a ray, by
depth; `ray_index (S,)` says which ray each sample belongs to. Every sample carries its own interval
length `delta`, so samples of different people that interleave in depth composite correctly (layered
rendering: each person's samples cover that person's own step).
"""
from __future__ import annotations

import torch


def sort_samples(ray_index: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
    """Permutation (S,) that orders samples by ray, then by depth `t` within a ray."""
    order = torch.argsort(t)
    return order[torch.argsort(ray_index[order], stable=True)]


def sample_alpha(sigma: torch.Tensor, delta: torch.Tensor) -> torch.Tensor:
    """alpha (S,) = 1 - exp(-relu(sigma) * delta) for raw densities sigma (S,) and intervals delta (S,)."""
    return 1.0 - torch.exp(-torch.relu(sigma) * delta)


def transmittance(sigma: torch.Tensor, delta: torch.Tensor, ray_index: torch.Tensor) -> torch.Tensor:
    """Transmittance (S,) in front of each sample: T_i = exp(-sum_{j<i, same ray} relu(sigma_j) delta_j).

    Samples must be sorted (`sort_samples`). The running sum is taken in float64 over the whole packed
    list and the value at each ray's first sample subtracted, so long batches lose no precision.
    """
    tau = (torch.relu(sigma) * delta).double()
    exclusive = torch.cumsum(tau, 0) - tau
    if tau.numel() == 0:
        return tau.float()
    first = torch.ones_like(ray_index, dtype=torch.bool)
    first[1:] = ray_index[1:] != ray_index[:-1]
    start_value = exclusive[first]  # one per ray present, in order
    segment = torch.cumsum(first.long(), 0) - 1
    return torch.exp(-(exclusive - start_value[segment])).to(sigma.dtype)


def composite_weights(sigma: torch.Tensor, delta: torch.Tensor, ray_index: torch.Tensor) -> torch.Tensor:
    """Compositing weights w_i = T_i alpha_i (S,) of sorted samples; their per-ray sum is the opacity."""
    return transmittance(sigma, delta, ray_index) * sample_alpha(sigma, delta)


def ray_sum(values: torch.Tensor, ray_index: torch.Tensor, num_rays: int) -> torch.Tensor:
    """Per-ray sums (R, ...) of per-sample values (S, ...)."""
    out = values.new_zeros((num_rays,) + tuple(values.shape[1:]))
    return out.index_add(0, ray_index, values)


def composite_rays(
    weights: torch.Tensor, rgb: torch.Tensor, t: torch.Tensor, ray_index: torch.Tensor, num_rays: int,
    background: torch.Tensor,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Colour, opacity and depth per ray.

    Args:
        weights: (S,) compositing weights; rgb: (S, 3) sample colours; t: (S,) sample depths.
        ray_index: (S,) ray of each sample; num_rays: R.
        background: (3,) or (R, 3) colour behind the people.
    Returns:
        colour (R, 3) = sum w c + (1 - opacity) background; opacity (R,) = sum w;
        depth (R,) = sum w t / opacity (0 where the ray hits nothing).
    """
    opacity = ray_sum(weights, ray_index, num_rays)
    colour = ray_sum(weights[:, None] * rgb, ray_index, num_rays) + (1.0 - opacity)[:, None] * background
    depth = ray_sum(weights * t, ray_index, num_rays) / opacity.clamp_min(1e-6)
    return colour, opacity, depth


def person_opacity(weights: torch.Tensor, ray_index: torch.Tensor, person: torch.Tensor, num_rays: int,
                   num_people: int) -> torch.Tensor:
    """Per-person opacity (R, P): the weights summed with a one-hot person id (layered rendering)."""
    flat = ray_index * num_people + person
    out = weights.new_zeros(num_rays * num_people).index_add(0, flat, weights)
    return out.view(num_rays, num_people)
