"""Realistic errors of a video-segmentation mask (as SAM-Track gives: one mask for all people).

Real masks wobble at the boundary (a few pixels, spatially correlated), miss small interior patches
(holes, often at low-contrast clothing) and pick up small blobs of background near the people. This
module applies those three errors to an exact rendered mask, reproducibly from a generator.
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np


@dataclass(frozen=True)
class MaskErrors:
    """Parameters of the mask degradation.

    Attributes:
        boundary_px: std (pixels) of the boundary displacement; 0 disables jitter.
        boundary_cell: correlation length (pixels) of the displacement along the boundary.
        holes: expected number of interior holes per mask (Poisson).
        blobs: expected number of spurious background blobs per mask (Poisson).
        blob_radius: (min, max) radius in pixels of holes and blobs.
    """

    boundary_px: float = 1.5
    boundary_cell: float = 8.0
    holes: float = 0.6
    blobs: float = 0.4
    blob_radius: tuple[float, float] = (1.5, 4.0)


def _smooth_noise(shape: tuple[int, int], cell: float, rng: np.random.Generator) -> np.ndarray:
    """(H, W) zero-mean unit-std noise correlated over `cell` pixels (bicubic upsampled lattice)."""
    H, W = shape
    gh, gw = int(np.ceil(H / cell)) + 2, int(np.ceil(W / cell)) + 2
    coarse = rng.normal(0.0, 1.0, (gh, gw)).astype(np.float32)
    fine = cv2.resize(coarse, (int(gw * cell), int(gh * cell)), interpolation=cv2.INTER_CUBIC)[:H, :W]
    return fine / max(float(fine.std()), 1e-6)


def degrade_mask(mask: np.ndarray, rng: np.random.Generator, errors: MaskErrors = MaskErrors()) -> np.ndarray:
    """Apply boundary jitter, holes and blobs to a mask.

    Args:
        mask: (H, W) bool exact mask.
        rng: randomness.
        errors: the error model.
    Returns:
        (H, W) bool degraded mask (an empty mask stays empty).
    """
    mask = np.asarray(mask, dtype=bool)
    if not mask.any():
        return mask.copy()
    m8 = mask.astype(np.uint8)
    inside = cv2.distanceTransform(m8, cv2.DIST_L2, 3)
    outside = cv2.distanceTransform(1 - m8, cv2.DIST_L2, 3)
    signed = np.where(mask, inside - 0.5, 0.5 - outside)  # > 0 inside, ~0 on the boundary
    if errors.boundary_px > 0:
        signed = signed + errors.boundary_px * _smooth_noise(mask.shape, errors.boundary_cell, rng)
    out = (signed > 0).astype(np.uint8)
    lo, hi = errors.blob_radius
    for count, where, value in ((rng.poisson(errors.holes), inside > hi + 1, 0),
                                (rng.poisson(errors.blobs), (outside > 1) & (outside < 12), 1)):
        rows, cols = np.nonzero(where)
        if len(rows) == 0:
            continue
        for k in rng.integers(0, len(rows), count):
            axes = (int(round(rng.uniform(lo, hi))), int(round(rng.uniform(lo, hi))))
            cv2.ellipse(out, (int(cols[k]), int(rows[k])), axes, float(rng.uniform(0, 180)), 0, 360, value, -1)
    return out.astype(bool)
