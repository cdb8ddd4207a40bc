"""Layout of a multiresolution hash grid: one flat feature table split into levels.

Shared by every backend (naive, torch, cpp) so that they index the same table identically.

Conventions (Instant-NGP, Mueller et al. 2022, with a vertex-aligned grid):
  - level l has ``res_l = floor(base_resolution * per_level_scale**l)`` cells per axis, hence
    ``(res_l + 1)**3`` vertices on [0, 1]^3;
  - a level whose vertices fit in the table (``(res_l + 1)**3 <= 2**log2_hashmap_size``) is stored
    densely, ``index = cx + (res+1) * (cy + (res+1) * cz)``; finer levels are hashed,
    ``index = (cx * 1 ^ cy * 2654435761 ^ cz * 805459861) mod 2**log2_hashmap_size`` in uint32
    arithmetic (only the low bits survive the mod, so int64 arithmetic gives the same result);
  - a point x is clamped to [0, 1]^3, its position on level l is ``p = x * res_l``, its cell
    ``c = min(floor(p), res_l - 1)`` (so x = 1 lies in the last cell with fraction 1) and its
    fraction ``f = p - c`` in [0, 1]; the 8 corners are blended trilinearly.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import torch

HASH_PRIMES = (1, 2654435761, 805459861)


@dataclass(frozen=True)
class GridLayout:
    """Where each level lives in the flat ``(rows, features)`` table.

    Attributes:
        resolutions: cells per axis of each level, (L,).
        offsets: first table row of each level, (L + 1,); the last entry is the row count.
        hashed: whether each level is hashed (True) or dense (False), (L,).
        hashmap_size: rows of a hashed level, a power of two.
        features: features per level (table columns).
    """

    resolutions: tuple[int, ...]
    offsets: tuple[int, ...]
    hashed: tuple[bool, ...]
    hashmap_size: int
    features: int

    @property
    def levels(self) -> int:
        return len(self.resolutions)

    @property
    def rows(self) -> int:
        return self.offsets[-1]

    def level_rows(self, level: int) -> int:
        return self.offsets[level + 1] - self.offsets[level]


def make_grid_layout(
    levels: int, features: int, log2_hashmap_size: int, base_resolution: int, per_level_scale: float
) -> GridLayout:
    """Resolutions, dense/hashed split and row offsets of a hash grid (see module docstring)."""
    hashmap_size = 1 << log2_hashmap_size
    resolutions, offsets, hashed = [], [0], []
    for level in range(levels):
        # The epsilon keeps exact products (16 * 1.5**2 = 36) from flooring down through rounding.
        res = max(1, int(math.floor(base_resolution * per_level_scale**level + 1e-9)))
        dense_rows = (res + 1) ** 3
        is_hashed = dense_rows > hashmap_size
        resolutions.append(res)
        hashed.append(is_hashed)
        offsets.append(offsets[-1] + (hashmap_size if is_hashed else dense_rows))
    return GridLayout(tuple(resolutions), tuple(offsets), tuple(hashed), hashmap_size, features)


def corner_bits(device: torch.device | str = "cpu") -> torch.Tensor:
    """The 8 cube corners as (8, 3) int64 offsets, corner c = (c & 1, c >> 1 & 1, c >> 2 & 1)."""
    c = torch.arange(8, device=device)
    return torch.stack([c & 1, (c >> 1) & 1, (c >> 2) & 1], dim=-1)
