"""A smooth analytic canonical field (blobs along the toy body, striped colour) for renderer tests:
known densities make compositing checkable and its spatial gradients make pose gradients meaningful."""
from __future__ import annotations

import torch


class BlobField(torch.nn.Module):
    """density(x) = peak * sum_i relu(1 - |x - c_i| / r)^2 (canonical space), colour = striped."""

    def __init__(self, centers: torch.Tensor, radius: float = 0.12, peak: float = 300.0):
        super().__init__()
        self.register_buffer("centers", centers)
        self.radius, self.peak = radius, peak

    @classmethod
    def for_toy_body(cls, **kwargs) -> "BlobField":
        torso = [[0.0, y, 0.0] for y in (0.05, 0.2, 0.35, 0.5)]
        legs = [[sx * (0.1 + 0.577 * abs(y)), y, 0.0] for sx in (1, -1) for y in (-0.1, -0.3, -0.5, -0.7)]
        return cls(torch.tensor(torso + legs), **kwargs)

    def density(self, x: torch.Tensor) -> torch.Tensor:
        d = torch.cdist(x, self.centers)
        return self.peak * (torch.relu(1.0 - d / self.radius) ** 2).sum(-1)

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        rgb = 0.5 + 0.4 * torch.sin(torch.stack([12 * x[:, 1], 9 * x[:, 0] + 1, 7 * x[:, 2] + 2], -1))
        return self.density(x), rgb
