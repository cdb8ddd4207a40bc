"""Hash-grid encoding in plain PyTorch: the naive reference and a vectorised fast path.

``encode_naive`` is the textbook formulation (per level, a gather of the 8 corners, autograd backward); it is
the reference the other backends are tested against, and the baseline of ``bench/hashgrid.py``.
``encode_torch`` does all levels and corners in one gather with a hand-written backward
(``index_add_`` into the table, analytic d(out)/dx); it is what runs on CUDA and the CPU fallback when
the C++ extension cannot be built. Both follow the conventions of ``hash_kernels.py``.
"""
from __future__ import annotations

import functools

import torch

from .hash_kernels import HASH_PRIMES, GridLayout, corner_bits


def encode_naive(x: torch.Tensor, table: torch.Tensor, layout: GridLayout) -> torch.Tensor:
    """Reference encoding, differentiable through autograd w.r.t. ``x`` and ``table``.

    The plain PyTorch formulation (as per-level ``nn.Embedding`` implementations do it): per level, one
    gather of the 8 corners and a weighted sum; autograd's backward scatters with ``index_add``.
    Args:
        x: (N, 3) points, clamped to [0, 1]^3 (zero gradient outside).
        table: (rows, F) features of all levels, rows = layout.rows.
    Returns:
        (N, L * F) features, level-major.
    """
    x = x.clamp(0.0, 1.0)
    bits = corner_bits(x.device)
    mask = layout.hashmap_size - 1
    level_tables = table.split([layout.level_rows(level) for level in range(layout.levels)])
    outs = []
    for level, res in enumerate(layout.resolutions):
        pos = x * res
        cell = torch.floor(pos).clamp(max=res - 1)  # float, no gradient
        frac = pos - cell
        c = cell.long()[:, None, :] + bits  # (N, 8, 3) corner vertices
        if layout.hashed[level]:
            idx = (c[..., 0] * HASH_PRIMES[0] ^ c[..., 1] * HASH_PRIMES[1] ^ c[..., 2] * HASH_PRIMES[2]) & mask
        else:
            idx = c[..., 0] + (res + 1) * (c[..., 1] + (res + 1) * c[..., 2])
        f = frac[:, None, :]
        w1 = torch.where(bits.bool(), f, 1.0 - f)  # (N, 8, 3)
        w = w1[..., 0] * w1[..., 1] * w1[..., 2]
        values = level_tables[level].index_select(0, idx.reshape(-1)).reshape(x.shape[0], 8, layout.features)
        outs.append((w[..., None] * values).sum(dim=1))
    return torch.cat(outs, dim=1)


@functools.lru_cache(maxsize=32)
def _layout_tensors(layout: GridLayout, device: torch.device, dtype: torch.dtype) -> dict[str, torch.Tensor]:
    """Per-level constants of ``layout`` as tensors on ``device`` (cached: built once per device)."""
    res = torch.tensor(layout.resolutions, dtype=torch.int64, device=device)
    return {
        "res_f": res.to(dtype),
        "stride": (res + 1)[None, :, None],  # (1, L, 1)
        "offsets": torch.tensor(layout.offsets[:-1], dtype=torch.int64, device=device)[None, :, None],
        "hashed": torch.tensor(layout.hashed, dtype=torch.bool, device=device)[None, :, None],
        "ends": torch.arange(2, device=device),  # lower and upper vertex of a cell, per axis
    }


def _per_axis(v: torch.Tensor, axis: int) -> torch.Tensor:
    """(N, L, 2) values of one axis -> broadcastable (N, L, 2z, 2y, 2x) view; flattening the last three
    dims of a broadcast product gives corner k = bx + 2 by + 4 bz (the order of ``corner_bits``)."""
    shape = [v.shape[0], v.shape[1], 1, 1, 1]
    shape[4 - axis] = 2
    return v.reshape(shape)


def _corners(x: torch.Tensor, layout: GridLayout) -> tuple[torch.Tensor, torch.Tensor, dict]:
    """Table rows and per-axis interpolation factors of the 8 corners of every level.

    Per-axis terms are computed on (N, L, 3, 2) and broadcast once into the 8 corners, so no (N, L, 8, 3)
    intermediate is made.
    Args:
        x: (N, 3) points already clamped to [0, 1]^3.
    Returns:
        idx: (N, L, 8) int64 table rows; w1: (N, L, 3, 2) factors {1 - f_d, f_d} of each axis d;
        the layout tensors.
    """
    t = _layout_tensors(layout, x.device, x.dtype)
    n, levels = x.shape[0], layout.levels
    pos = x[:, None, :] * t["res_f"][None, :, None]  # (N, L, 3)
    cell = torch.minimum(torch.floor(pos), (t["res_f"] - 1)[None, :, None])
    frac = pos - cell
    v = cell.long()[..., None] + t["ends"]  # (N, L, 3, 2) vertex coordinates per axis
    h = [_per_axis(v[:, :, d] * HASH_PRIMES[d], d) for d in range(3)]
    hashed = (h[0] ^ h[1] ^ h[2]).reshape(n, levels, 8) & (layout.hashmap_size - 1)
    s = t["stride"]
    dense = (_per_axis(v[:, :, 0], 0) + _per_axis(v[:, :, 1] * s, 1) + _per_axis(v[:, :, 2] * (s * s), 2))
    idx = torch.where(t["hashed"], hashed, dense.reshape(n, levels, 8)) + t["offsets"]
    w1 = torch.stack([1.0 - frac, frac], dim=-1)
    return idx, w1, t


def _corner_weights(w1: torch.Tensor) -> torch.Tensor:
    """(N, L, 3, 2) per-axis factors -> (N, L, 8) trilinear weights, multiplied in axis order."""
    n, levels = w1.shape[:2]
    w = _per_axis(w1[:, :, 0], 0) * _per_axis(w1[:, :, 1], 1) * _per_axis(w1[:, :, 2], 2)
    return w.reshape(n, levels, 8)


class _TorchHashGrid(torch.autograd.Function):
    """Vectorised encoding with an explicit backward: recomputes the corners instead of storing them."""

    @staticmethod
    def forward(ctx, x: torch.Tensor, table: torch.Tensor, layout: GridLayout) -> torch.Tensor:
        idx, w1, _ = _corners(x.clamp(0.0, 1.0), layout)
        out = (_corner_weights(w1)[..., None] * table[idx]).sum(dim=2)  # (N, L, F)
        ctx.save_for_backward(x, table)
        ctx.layout = layout
        return out.reshape(x.shape[0], layout.levels * layout.features)

    @staticmethod
    @torch.autograd.function.once_differentiable
    def backward(ctx, grad_out: torch.Tensor):
        x, table = ctx.saved_tensors
        layout: GridLayout = ctx.layout
        n, levels, f = x.shape[0], layout.levels, layout.features
        g = grad_out.reshape(n, levels, f)
        idx, w1, t = _corners(x.clamp(0.0, 1.0), layout)
        grad_table = None
        if ctx.needs_input_grad[1]:
            contrib = (_corner_weights(w1)[..., None] * g[:, :, None, :]).reshape(-1, f)
            grad_table = torch.zeros_like(table).index_add_(0, idx.reshape(-1), contrib)
        grad_x = None
        if ctx.needs_input_grad[0]:
            # d out / d f_d: the other two axes' factors times (upper - lower) corner values along d.
            s = (table[idx] * g[:, :, None, :]).sum(dim=-1).reshape(n, levels, 2, 2, 2)  # (N, L, z, y, x)
            wx, wy, wz = (_per_axis(w1[:, :, d], d) for d in range(3))
            gx = (s * wy * wz).sum(dim=(2, 3))  # (N, L, 2): over the x ends
            gy = (s * wx * wz).sum(dim=(2, 4))
            gz = (s * wx * wy).sum(dim=(3, 4))
            grad_f = torch.stack([gx[..., 1] - gx[..., 0], gy[..., 1] - gy[..., 0], gz[..., 1] - gz[..., 0]], -1)
            grad_x = (grad_f * t["res_f"][None, :, None]).sum(dim=1)
            grad_x = grad_x * ((x >= 0.0) & (x <= 1.0)).to(x.dtype)  # clamp passes no gradient outside
        return grad_x, grad_table, None


def encode_torch(x: torch.Tensor, table: torch.Tensor, layout: GridLayout) -> torch.Tensor:
    """Vectorised encoding (any device); same contract as ``encode_naive``.

    Args:
        x: (N, 3) points, clamped to [0, 1]^3 (zero gradient outside).
        table: (rows, F), same dtype and device as ``x``.
    Returns:
        (N, L * F) features.
    """
    return _TorchHashGrid.apply(x, table, layout)
