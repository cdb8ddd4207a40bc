"""Canonical radiance field of one person: hash-grid features, a small density MLP and a colour MLP.

As in the release (InstantAvatar's field): density MLP 1 x 64 -> 16 whose output 0 is the raw density
(relu'd at compositing) and outputs 1..15 are geometry features; colour MLP 2 x 64 -> 3 with a sigmoid;
no view direction. Inputs are canonical points normalised by a cube around the canonical body (1.2 x its
largest half-extent); points outside the cube have zero density.
"""
from __future__ import annotations

from dataclasses import dataclass, field as dc_field

import torch
from torch import nn

from avatarpose_core.avatar.encoding import HashGridConfig, HashGridEncoding


@dataclass(frozen=True)
class FieldConfig:
    """Encoding sizes and MLP widths; `bbox_scale` pads the canonical body's cube. `density_bias` is the
    initial raw density: with relu'd raw densities a field that starts negative everywhere gets no
    gradient, so it starts as a faint fog inside the body shell (about 5% alpha per 5 mm step)."""

    encoding: HashGridConfig = dc_field(default_factory=HashGridConfig)
    hidden: int = 64
    density_layers: int = 1
    geo_features: int = 16
    color_layers: int = 2
    bbox_scale: float = 1.2
    density_bias: float = 10.0


def mlp(in_dim: int, hidden: int, layers: int, out_dim: int) -> nn.Sequential:
    """`layers` hidden ReLU layers of width `hidden`, then a linear output."""
    mods: list[nn.Module] = []
    dim = in_dim
    for _ in range(layers):
        mods += [nn.Linear(dim, hidden), nn.ReLU(inplace=True)]
        dim = hidden
    mods.append(nn.Linear(dim, out_dim))
    return nn.Sequential(*mods)


def cube_bounds(vertices: torch.Tensor, scale: float) -> tuple[torch.Tensor, torch.Tensor]:
    """Centre (3,) and half side (scalar tensor) of the cube around vertices (V, 3): scale x max half-extent."""
    lo, hi = vertices.amin(0), vertices.amax(0)
    return 0.5 * (lo + hi), scale * 0.5 * (hi - lo).max()


class CanonicalField(nn.Module):
    """Density and colour of canonical points of one person.

    Args:
        config: sizes.
        canonical_vertices: (V, 3) the body in the canonical pose, which fixes the normalisation cube.
    """

    def __init__(self, config: FieldConfig, canonical_vertices: torch.Tensor,
                 generator: torch.Generator | None = None):
        super().__init__()
        self.config = config
        center, half = cube_bounds(canonical_vertices.detach().float(), config.bbox_scale)
        self.register_buffer("center", center)
        self.register_buffer("half_side", half)
        self.encoding = HashGridEncoding(config.encoding, generator=generator)
        self.density_net = mlp(self.encoding.output_dim, config.hidden, config.density_layers, config.geo_features)
        self.color_net = mlp(config.geo_features - 1, config.hidden, config.color_layers, 3)
        with torch.no_grad():
            self.density_net[-1].bias[0] = config.density_bias

    def normalize(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Canonical points (N, 3) -> cube coordinates (N, 3) in [0, 1]^3 and inside (N,) bool."""
        u = (x - self.center) / (2.0 * self.half_side) + 0.5
        return u, ((u >= 0.0) & (u <= 1.0)).all(-1)

    def _features(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        u, inside = self.normalize(x)
        h = self.density_net(self.encoding(u.clamp(0.0, 1.0)))
        sigma = torch.where(inside, h[:, 0], torch.zeros_like(h[:, 0]))
        return sigma, h[:, 1:]

    def density(self, x: torch.Tensor) -> torch.Tensor:
        """Raw density (N,) of canonical points (N, 3) (relu'd by the renderer)."""
        return self._features(x)[0]

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Raw density (N,) and colour (N, 3) in [0, 1] of canonical points (N, 3)."""
        sigma, geo = self._features(x)
        return sigma, torch.sigmoid(self.color_net(geo))
