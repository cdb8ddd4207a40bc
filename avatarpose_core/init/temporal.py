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


def temporal_outliers(x: np.ndarray, radius: int, threshold: float) -> np.ndarray:
    """(F, J) True where a joint is further than `threshold` (m) from its median over the frames within
    `radius` (at least three of them known): a one-off wrong detection the views could not outvote.

    Args:
        x: (F, J, 3) one track's joints, NaN where unknown.
    """
    F = len(x)
    out = np.zeros(x.shape[:2], dtype=bool)
    if F < 3 or radius < 1:
        return out
    pad = np.pad(x, [(radius, radius), (0, 0), (0, 0)], constant_values=np.nan)
    windows = np.stack([pad[o:o + F] for o in range(2 * radius + 1)])          # (W, F, J, 3)
    count = np.isfinite(windows).all(-1).sum(0)                                   # (F, J)
    ordered = np.sort(windows, axis=0)                                            # NaN last
    lo = np.maximum(count - 1, 0) // 2
    hi = count // 2
    pick = lambda k: np.take_along_axis(ordered, np.broadcast_to(k[None, ..., None], (1,) + x.shape), 0)[0]  # noqa: E731
    med = 0.5 * (pick(lo) + pick(hi))
    with np.errstate(invalid="ignore"):
        dist = np.linalg.norm(x - med, axis=-1)
    return (count >= 3) & (dist > threshold)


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


def constant_bone_lengths(x: np.ndarray, chains: tuple[tuple[int, int], ...],
                          lengths: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Give a track's limbs constant lengths: each child joint moves along its bone to the median length.

    A person's bones do not stretch, while triangulation errors do. Chains are applied in order, so list
    parents first (shoulder-elbow before elbow-wrist): each child moves only along the line from its
    already corrected parent, the least move that gives the bone its length (the median over frames of
    that same parent-child distance).

    Args:
        x: (F, J, 3) one track's joints over frames (NaN where unknown).
        chains: (parent, child) joint pairs.
        lengths: (L,) known lengths (e.g. from earlier windows); None or NaN entries use this track's median.
    Returns:
        corrected (F, J, 3) copy and the (L,) lengths used (NaN where a bone was never seen).
    """
    out = np.array(x, dtype=np.float64)
    used = np.full(len(chains), np.nan) if lengths is None else np.array(lengths, dtype=np.float64)
    for k, (a, b) in enumerate(chains):
        bone = out[:, b] - out[:, a]                        # from the corrected parent to the measured child
        norm = np.linalg.norm(bone, axis=-1)
        if not np.isfinite(used[k]):
            seen = norm[np.isfinite(norm)]
            used[k] = np.median(seen) if len(seen) else np.nan
        if np.isfinite(used[k]):
            ok = np.isfinite(norm) & (norm > 1e-9)
            out[ok, b] = out[ok, a] + bone[ok] / norm[ok, None] * used[k]
    return out, used
