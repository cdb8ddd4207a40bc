"""The shared-volume kernels in vectorised numpy: the fallback where numba is not installed.

Same columns, tie rule and arithmetic as the numba kernels of `shared_volume` (so the same crossings to
the last bit): every (triangle, column in its bounding box) pair of a chunk of triangles is tested at
once, and the crossings of both meshes are merged by one sort on (column, z).
"""
from __future__ import annotations

import numpy as np


def column_crossings_numpy(vertices: np.ndarray, faces: np.ndarray, x0: float, y0: float, voxel: float,
                           nx: int, ny: int, margin: float,
                           chunk: int = 4096) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Crossings of a mesh with the columns, as (column index, z, step +-1) arrays in no order.

    A triangle's columns are those whose centres lie in its bounding box widened by `margin` columns.
    """
    xy = vertices[:, :2]
    tri = xy[faces]  # (F, 3, 2)
    area2 = ((tri[:, 1, 0] - tri[:, 0, 0]) * (tri[:, 2, 1] - tri[:, 0, 1])
             - (tri[:, 2, 0] - tri[:, 0, 0]) * (tri[:, 1, 1] - tri[:, 0, 1]))
    lo = np.ceil((tri.min(1) - [x0, y0]) / voxel - 0.5 - margin).astype(np.int64)
    hi = np.floor((tri.max(1) - [x0, y0]) / voxel - 0.5 + margin).astype(np.int64)
    lo, hi = np.maximum(lo, 0), np.minimum(hi, [nx - 1, ny - 1])
    keep = np.flatnonzero((area2 != 0) & np.all(hi >= lo, axis=1))
    columns, zs, steps = [], [], []
    for start in range(0, len(keep), chunk):
        f = keep[start:start + chunk]
        n = hi[f] - lo[f] + 1
        counts = n[:, 0] * n[:, 1]
        owner = np.repeat(np.arange(len(f)), counts)
        local = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
        fo = f[owner]
        i = lo[fo, 0] + local // n[owner, 1]
        j = lo[fo, 1] + local % n[owner, 1]
        px, py = x0 + (i + 0.5) * voxel, y0 + (j + 0.5) * voxel
        s = np.where(area2[fo] > 0, 1.0, -1.0)
        ids = faces[fo]
        w = [_edge_weights(vertices, ids[:, (k + 1) % 3], ids[:, (k + 2) % 3], px, py, s) for k in range(3)]
        inside = (w[0] >= 0) & (w[1] >= 0) & (w[2] >= 0)
        z = (w[0] * vertices[ids[:, 0], 2] + w[1] * vertices[ids[:, 1], 2] + w[2] * vertices[ids[:, 2], 2]) \
            / (w[0] + w[1] + w[2])
        columns.append((i * ny + j)[inside])
        zs.append(z[inside])
        steps.append(np.where(s < 0, 1, -1)[inside])
    if not columns:
        return np.zeros(0, np.int64), np.zeros(0), np.zeros(0, np.int64)
    return np.concatenate(columns), np.concatenate(zs), np.concatenate(steps)


def _edge_weights(vertices: np.ndarray, u: np.ndarray, v: np.ndarray, px: np.ndarray, py: np.ndarray,
                  s: np.ndarray) -> np.ndarray:
    """`shared_volume._edge_weight` for arrays of edges and column centres."""
    swap = u > v
    a, b = np.where(swap, v, u), np.where(swap, u, v)
    sign = np.where(swap, -s, s)
    e = sign * ((vertices[b, 0] - vertices[a, 0]) * (py - vertices[a, 1])
                - (vertices[b, 1] - vertices[a, 1]) * (px - vertices[a, 0]))
    dx, dy = s * (vertices[v, 0] - vertices[u, 0]), s * (vertices[v, 1] - vertices[u, 1])
    tie = np.where((dy < 0) | ((dy == 0) & (dx > 0)), 1e-300, -1e-300)
    return np.where(e != 0.0, e, tie)


def shared_length_numpy(crossings_a: tuple, crossings_b: tuple) -> float:
    """Total length (m), over all columns, where both meshes' winding counts are > 0."""
    column = np.concatenate([crossings_a[0], crossings_b[0]])
    z = np.concatenate([crossings_a[1], crossings_b[1]])
    step_a = np.concatenate([crossings_a[2], np.zeros_like(crossings_b[2])])
    step_b = np.concatenate([np.zeros_like(crossings_a[2]), crossings_b[2]])
    if len(z) < 2:
        return 0.0
    order = np.lexsort((np.arange(len(z)) >= len(crossings_a[1]), z, column))  # ties: a first, as numba
    column, z, step_a, step_b = column[order], z[order], step_a[order], step_b[order]
    first = np.r_[True, column[1:] != column[:-1]]
    group = np.cumsum(first) - 1
    wa, wb = np.cumsum(step_a), np.cumsum(step_b)  # running counts, made per column below
    start = np.flatnonzero(first)
    wa -= (wa[start] - step_a[start])[group]
    wb -= (wb[start] - step_b[start])[group]
    both = (wa[:-1] > 0) & (wb[:-1] > 0) & (column[1:] == column[:-1])
    return float(np.sum((z[1:] - z[:-1])[both]))
