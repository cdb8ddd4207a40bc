"""Occupancy grid of one person in its root (pelvis) frame, for empty-space skipping.

The grid is a cube of `resolution^3` cells centred on the rest body; the root frame moves rigidly with
the pelvis, so one grid serves every frame of a window (it holds the union over the window's poses).
It starts as the cells near the posed bodies (with an empty cache) and is refreshed from the field during
training as in the release: cache = max(decay * cache, sigma); occ = 1 - exp(-density_scale * cache);
3^3 max-pool; occupied where occ > min(mean(occ), threshold); only the largest connected component is
kept. Cells never near the body stay empty (the deformer gives them zero density anyway).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F
from scipy import ndimage

from avatarpose_core.avatar.deformer import apply_affine


@dataclass(frozen=True)
class OccupancyConfig:
    """Grid `resolution` per axis over a cube of `half_extent` metres; update constants of the release."""

    resolution: int = 64
    half_extent: float = 1.1
    decay: float = 0.8
    density_scale: float = 0.01
    threshold: float = 0.01
    init_margin: float = 0.05


def occupancy_from_cache(cache: torch.Tensor, support: torch.Tensor, density_scale: float,
                         threshold: float) -> torch.Tensor:
    """Occupied cells (R, R, R) bool from the density cache (R, R, R), within `support` (R, R, R) bool.

    occ = 1 - exp(-density_scale cache), 3^3 max-pooled, thresholded at min(mean, threshold), largest
    connected component (26-connectivity) kept.
    """
    occ = 1.0 - torch.exp(-density_scale * cache.clamp_min(0.0))
    occ = F.max_pool3d(occ[None, None], kernel_size=3, stride=1, padding=1)[0, 0]
    occupied = (occ > min(float(occ.mean()), threshold)) & support
    labels, count = ndimage.label(occupied.cpu().numpy(), structure=np.ones((3, 3, 3)))
    if count > 1:
        sizes = np.bincount(labels.ravel())[1:]
        occupied = torch.as_tensor(labels == (1 + int(np.argmax(sizes))), device=cache.device)
    return occupied


class OccupancyGrid(torch.nn.Module):
    """The grid (buffers, so `state_dict` saves and a later window warm-starts from it)."""

    def __init__(self, center: torch.Tensor, config: OccupancyConfig = OccupancyConfig()):
        super().__init__()
        self.config = config
        r = config.resolution
        self.register_buffer("center", torch.as_tensor(center, dtype=torch.float32).reshape(3))
        self.register_buffer("cache", torch.zeros(r, r, r))
        self.register_buffer("support", torch.zeros(r, r, r, dtype=torch.bool))
        self.register_buffer("occupied", torch.zeros(r, r, r, dtype=torch.bool))

    @property
    def cell_size(self) -> float:
        return 2.0 * self.config.half_extent / self.config.resolution

    def cell_index(self, points_root: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Flat cell index (N,) long of root-frame points (N, 3), and inside (N,) bool."""
        r = self.config.resolution
        ijk = torch.floor((points_root - self.center + self.config.half_extent) / self.cell_size).long()
        inside = ((ijk >= 0) & (ijk < r)).all(-1)
        ijk = ijk.clamp(0, r - 1)
        return (ijk[:, 0] * r + ijk[:, 1]) * r + ijk[:, 2], inside

    def cell_centers(self) -> torch.Tensor:
        """(R^3, 3) root-frame centres of all cells, in flat index order."""
        r = self.config.resolution
        axis = (torch.arange(r, device=self.center.device) + 0.5) * self.cell_size - self.config.half_extent
        grid = torch.stack(torch.meshgrid(axis, axis, axis, indexing="ij"), -1).reshape(-1, 3)
        return grid + self.center

    def cell_center(self, flat: torch.Tensor) -> torch.Tensor:
        """Root-frame centres (N, 3) of cells with flat indices (N,)."""
        r = self.config.resolution
        ijk = torch.stack([flat // (r * r), (flat // r) % r, flat % r], -1).float()
        return (ijk + 0.5) * self.cell_size - self.config.half_extent + self.center

    def is_occupied(self, points_root: torch.Tensor, near: torch.Tensor | None = None) -> torch.Tensor:
        """(N,) bool: root-frame points (N, 3) that fall in occupied cells (and, if given, in the cells
        `near` (R, R, R) of one frame's body)."""
        flat, inside = self.cell_index(points_root)
        grid = self.occupied if near is None else self.occupied & near
        return grid.reshape(-1)[flat] & inside

    def near_cells(self, vertices_root: torch.Tensor) -> torch.Tensor:
        """(R, R, R) bool: cells within init_margin (plus up to a cell) of a vertex of the body (V, 3)
        (root frame), a superset of the cells where this pose can have density: the cells holding a
        vertex, dilated by a cube max-pool (fast: no search over the grid)."""
        r, h = self.config.resolution, self.cell_size
        n = int(np.ceil(self.config.init_margin / h + 0.5))
        flat, inside = self.cell_index(vertices_root.detach().to(self.center.device))
        hit = torch.zeros(r ** 3, device=self.center.device)
        hit[flat[inside]] = 1.0
        near = hit.reshape(1, 1, r, r, r)
        for axis in range(3):  # separable cube dilation
            k = [1, 1, 1]
            k[axis] = 2 * n + 1
            pad = [0, 0, 0]
            pad[axis] = n
            near = F.max_pool3d(near, kernel_size=tuple(k), stride=1, padding=tuple(pad))
        return near.reshape(r, r, r) > 0

    def init_from_bodies(self, vertices_root: list[torch.Tensor]) -> None:
        """Support and occupancy from posed bodies: the union of their `near_cells` (list of (V, 3)
        root-frame vertices, one per frame)."""
        r = self.config.resolution
        support = torch.zeros(r, r, r, dtype=torch.bool, device=self.center.device)
        for v in vertices_root:
            support |= self.near_cells(v)
        self.support.copy_(self.support | support)
        # New cells start occupied with an empty cache: the first update decides them from the field.
        self.occupied.copy_(self.occupied | support)

    def update(self, sigma: torch.Tensor) -> None:
        """Refresh from densities (R^3,) evaluated in each cell (0 where unknown or invalid)."""
        r = self.config.resolution
        cache = torch.maximum(self.cache * self.config.decay, sigma.detach().reshape(r, r, r).clamp_min(0.0))
        self.cache.copy_(cache)
        self.occupied.copy_(occupancy_from_cache(cache, self.support, self.config.density_scale,
                                                 self.config.threshold))

    def support_points(self, generator: torch.Generator | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        """Jittered root-frame points (M, 3) in the support cells and their flat indices (M,)."""
        flat = torch.nonzero(self.support.reshape(-1), as_tuple=True)[0]
        centers = self.cell_center(flat)
        jitter = (torch.rand(centers.shape, generator=generator) - 0.5).to(centers.device) * self.cell_size
        return centers + jitter, flat


def world_to_root(points: torch.Tensor, root_from_world: torch.Tensor) -> torch.Tensor:
    """World points (N, 3) -> root frame with the (3, 4) transform."""
    return apply_affine(root_from_world, points)
