"""Pushing synthetic people apart until no one is deeper inside another than a tolerance.

The depths come from `avatarpose_core.body.interpenetration` (the fast probe, which skips depths
under about one edge length: the tolerances used here are above that). People only move horizontally,
so feet stay on the floor, and the shifts are smoothed over time so the separation does not jerk.
"""

from __future__ import annotations

import numpy as np

from avatarpose_core.body.interpenetration import pair_penetration, penetration_per_frame


def separation_shifts(vertices: np.ndarray, faces: np.ndarray, tolerance: float,
                      depths: np.ndarray | None = None, max_rounds: int = 12) -> np.ndarray:
    """Horizontal shifts (P, T, 3) that bring every pair's penetration under `tolerance` per frame.

    Each round, for each frame and pair still deeper than the tolerance, both people move apart along
    the horizontal line between their centroids by half the excess depth (plus 2 mm). The shifts are
    then smoothed over time with a tent dilation (never smaller than needed at any frame).
    `depths` (T,), if given, are the measured per-frame depths: frames under the tolerance are skipped.
    """
    P, T = vertices.shape[:2]
    shifts = np.zeros((P, T, 3))
    for t in range(T):
        if depths is not None and depths[t] <= tolerance:
            continue
        for _ in range(max_rounds):
            moved = vertices[:, t] + shifts[:, t, None]
            worst = 0.0
            for a in range(P):
                for b in range(a + 1, P):
                    depth = pair_penetration(moved[a], moved[b], faces)
                    if depth <= tolerance:
                        continue
                    worst = max(worst, depth)
                    direction = moved[b].mean(0) - moved[a].mean(0)
                    direction[2] = 0.0
                    direction /= max(np.linalg.norm(direction), 1e-9)
                    step = 0.5 * (depth - tolerance) + 0.002
                    shifts[a, t] -= step * direction
                    shifts[b, t] += step * direction
            if worst <= tolerance:
                break
    return smooth_dilate(shifts, radius=3)


def separate_people(vertices: np.ndarray, faces: np.ndarray, tolerance: float, rounds: int = 4
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Push people apart until every frame is under `tolerance`; vertices (P, T, V, 3).

    Returns the horizontal shifts (P, T, 3) to add to each person's translation and the per-frame max
    depth (T,) before and after. Smoothing can leave a frame just over, so it measures and repeats.
    """
    P, T = vertices.shape[:2]
    total = np.zeros((P, T, 3))
    before = penetration_per_frame(vertices, faces) if P > 1 else np.zeros(T)
    after = before
    for _ in range(rounds):
        if after.max(initial=0.0) <= tolerance:
            break
        shifts = separation_shifts(vertices + total[:, :, None], faces, tolerance, after)
        total += shifts
        after = penetration_per_frame(vertices + total[:, :, None], faces)
    return total, before, after


def smooth_dilate(shifts: np.ndarray, radius: int) -> np.ndarray:
    """Per person, scale each frame's shift so its length is the tent-dilated length over frames."""
    length = np.linalg.norm(shifts, axis=-1)  # (P, T)
    T = length.shape[1]
    out = shifts.copy()
    for p in range(length.shape[0]):
        if not length[p].any():
            continue
        dilated = np.array([max(length[p, s] * (1 - abs(s - t) / (radius + 1))
                                for s in range(max(0, t - radius), min(T, t + radius + 1)))
                            for t in range(T)])
        # direction: nearest frame with a non-zero shift
        nonzero = np.flatnonzero(length[p] > 0)
        for t in range(T):
            src = nonzero[np.argmin(np.abs(nonzero - t))]
            out[p, t] = shifts[p, src] / length[p, src] * dilated[t]
    return out
