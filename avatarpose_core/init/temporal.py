"""Offline temporal clean-up of tracked 3D joints: gap filling and smoothing (pure numpy, NaN-aware)."""
from __future__ import annotations

import numpy as np


def fill_gaps(x: np.ndarray, max_gap: int) -> np.ndarray:
    """Linearly interpolate interior NaN runs of at most `max_gap` frames, per coordinate.

    Args:
        x: (F, ...) values over frames, NaN where unknown. Runs at the ends are left NaN (no extrapolation).
    Returns:
        (F, ...) copy with short gaps filled.
    """
    x = np.array(x, dtype=np.float64)
    flat = x.reshape(len(x), -1)
    frames = np.arange(len(x))
    for c in range(flat.shape[1]):
        col = flat[:, c]
        known = np.isfinite(col)
        if known.sum() < 2 or known.all():
            continue
        idx = np.nonzero(known)[0]
        gaps = np.diff(idx) - 1
        for start, gap in zip(idx[:-1], gaps):
            if 0 < gap <= max_gap:
                seg = frames[start + 1:start + 1 + gap]
                col[seg] = np.interp(seg, idx, col[idx])
    return flat.reshape(x.shape)


def smooth(x: np.ndarray, sigma: float) -> np.ndarray:
    """Gaussian smoothing over frames that ignores NaNs (normalised convolution); NaNs stay NaN.

    Args:
        x: (F, ...) values; sigma: standard deviation in frames (0 returns a copy).
    """
    x = np.array(x, dtype=np.float64)
    if sigma <= 0 or len(x) < 2:
        return x
    radius = int(np.ceil(3 * sigma))
    k = np.exp(-0.5 * (np.arange(-radius, radius + 1) / sigma) ** 2)
    known = np.isfinite(x)
    vals = np.where(known, x, 0.0)
    pad = [(radius, radius)] + [(0, 0)] * (x.ndim - 1)
    vals_p, known_p = np.pad(vals, pad), np.pad(known.astype(np.float64), pad)
    num = np.zeros_like(vals)
    den = np.zeros_like(vals)
    for o, weight in enumerate(k):
        num += weight * vals_p[o:o + len(x)]
        den += weight * known_p[o:o + len(x)]
    with np.errstate(invalid="ignore", divide="ignore"):
        out = num / den
    return np.where(known, out, np.nan)
