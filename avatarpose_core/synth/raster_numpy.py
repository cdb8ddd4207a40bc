"""The rasteriser kernel in vectorised numpy: the fallback where numba is not installed.

Same inputs, outputs and rules as `raster._raster_kernel` (pixel centres inside the triangle, inclusive
edges, strict depth test so the first-drawn face wins ties, perspective-correct barycentrics). All
(triangle, bounding-box pixel) pairs of a chunk of triangles are tested at once and resolved by a sort on
(pixel, depth, face). Measured 13-20x slower than the numba kernel (`python -m
avatarpose_core.bench.synth_speed`), which still keeps a 4-camera, 16-frame scene within budget.
"""
from __future__ import annotations

import numpy as np


def raster_kernel_numpy(uv: np.ndarray, z: np.ndarray, valid: np.ndarray, faces: np.ndarray, face_offset: int,
                        face_out: np.ndarray, depth_out: np.ndarray, bary_out: np.ndarray,
                        chunk: int = 4096) -> None:
    """Draw `faces` into the (H, W) buffers in place (see `raster.rasterize` for the arguments)."""
    height, width = depth_out.shape
    face_flat, depth_flat = face_out.reshape(-1), depth_out.reshape(-1)
    bary_flat = bary_out.reshape(-1, 3)
    tri, zt = uv[faces], z[faces]  # (F, 3, 2), (F, 3)
    x0, y0, x1, y1, x2, y2 = (tri[:, k, a] for k in range(3) for a in range(2))
    area = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0)
    lo = np.stack([np.maximum(np.ceil(tri[..., 0].min(1)), 0), np.maximum(np.ceil(tri[..., 1].min(1)), 0)], 1)
    hi = np.stack([np.minimum(np.floor(tri[..., 0].max(1)), width - 1),
                   np.minimum(np.floor(tri[..., 1].max(1)), height - 1)], 1)
    keep = valid[faces].all(1) & (np.abs(area) >= 1e-12) & (hi >= lo).all(1)
    ids = np.flatnonzero(keep)
    lo, hi = lo.astype(np.int64), hi.astype(np.int64)
    for s in range(0, len(ids), chunk):
        f = ids[s:s + chunk]
        nx, ny = hi[f, 0] - lo[f, 0] + 1, hi[f, 1] - lo[f, 1] + 1
        counts = nx * ny
        owner = np.repeat(np.arange(len(f)), counts)
        local = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
        fo = f[owner]
        px = (lo[fo, 0] + local % nx[owner]).astype(np.float64)
        py = (lo[fo, 1] + local // nx[owner]).astype(np.float64)
        inv = 1.0 / area[fo]
        b0 = ((x1[fo] - px) * (y2[fo] - py) - (x2[fo] - px) * (y1[fo] - py)) * inv
        b1 = ((x2[fo] - px) * (y0[fo] - py) - (x0[fo] - px) * (y2[fo] - py)) * inv
        b2 = 1.0 - b0 - b1
        inside = (b0 >= 0) & (b1 >= 0) & (b2 >= 0)
        fo, px, py = fo[inside], px[inside], py[inside]
        w = np.stack([b0[inside], b1[inside], b2[inside]], 1) / zt[fo]
        d = 1.0 / w.sum(1)
        pix = py.astype(np.int64) * width + px.astype(np.int64)
        order = np.lexsort((fo, d, pix))  # per pixel: nearest first, then the first-drawn face
        pix, d, fo, w = pix[order], d[order], fo[order], w[order]
        first = np.ones(len(pix), bool)
        first[1:] = pix[1:] != pix[:-1]
        pix, d, fo, w = pix[first], d[first], fo[first], w[first]
        better = d < depth_flat[pix]
        pix, d = pix[better], d[better]
        depth_flat[pix] = d
        face_flat[pix] = fo[better] + face_offset
        bary_flat[pix] = w[better] * d[:, None]
