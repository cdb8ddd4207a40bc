"""Confidence-weighted, outlier-robust multi-view triangulation of many points at once (numpy).

All functions take undistorted pixel coordinates (`Camera.undistort_points`) and the cameras' undistorted
projection matrices. Outlier views are rejected per point by exhaustive RANSAC over view pairs (with five
views, ten hypotheses): the pair whose triangulation has the largest confidence-weighted inlier set wins,
and the point is re-triangulated from its inliers. Distances are judged in metres at the point's depth
(pixel error x depth / focal length), so one threshold suits every camera and resolution. Two views whose
rays meet at the point at a small angle (`min_parallax_deg`: opposite cameras with the point near their
baseline, or cameras side by side) fix it only across the rays, not along them, so such a pair makes no
hypothesis and a point seen only by such pairs stays untriangulated.
"""
from __future__ import annotations

from dataclasses import dataclass
from itertools import combinations

import numpy as np


def triangulate_dlt(P: np.ndarray, uv: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Weighted linear triangulation (DLT rows, solved in least squares with the point's w = 1).

    Each view contributes the rows u P_3 - P_1 and v P_3 - P_2, normalised to unit length and scaled by
    the view's weight; the 3x3 normal equations are solved in one batched call (much faster than an
    SVD per point, and the same solution for points at finite distance).

    Args:
        P: (..., V, 3, 4) projection matrices (broadcast against the points).
        uv: (..., V, 2) undistorted pixels; w: (..., V) weights, 0 drops a view.
    Returns:
        (..., 3) points; NaN where fewer than two views have weight.
    """
    uv = np.nan_to_num(uv)
    rows = np.stack([uv[..., 0:1] * P[..., 2, :] - P[..., 0, :],
                     uv[..., 1:2] * P[..., 2, :] - P[..., 1, :]], axis=-2)          # (..., V, 2, 4)
    rows = rows / np.maximum(np.linalg.norm(rows, axis=-1, keepdims=True), 1e-12)
    A = (rows * w[..., None, None]).reshape(*rows.shape[:-3], -1, 4)                   # (..., 2V, 4)
    A3, a4 = A[..., :3], A[..., 3]
    M = np.einsum("...ri,...rj->...ij", A3, A3) + 1e-12 * np.eye(3)
    b = -np.einsum("...ri,...r->...i", A3, a4)
    X = np.linalg.solve(M, b[..., None])[..., 0]
    enough = (w > 0).sum(-1) >= 2
    return np.where(enough[..., None] & np.isfinite(X), X, np.nan)


def project(P: np.ndarray, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Project points X (..., 3) with P (V, 3, 4): pixels (..., V, 2) and depths (..., V)."""
    Xh = np.concatenate([X, np.ones_like(X[..., :1])], axis=-1)
    x = np.einsum("vij,...j->...vi", P, Xh)
    depth = x[..., 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        return x[..., :2] / depth[..., None], depth


@dataclass(frozen=True)
class TriangulationConfig:
    """Robust triangulation settings."""
    inlier_threshold: float = 0.06   # metres at the point's depth
    min_weight: float = 0.05         # detections below this confidence are ignored
    prior_radius: float = 0.25       # hypotheses near the point's prior (e.g. its last position) ...
    prior_vote: float = 0.5          # ... get up to this much extra support, falling to 0 at the radius
    min_parallax_deg: float = 10.0   # rays of a pair must meet at least this far from parallel (0: no check)


@dataclass
class Triangulation:
    """Result for N points: `points (N, 3)` (NaN if not triangulable), `inliers (N, V)` bool,
    `error (N,)` mean inlier reprojection error in metres, `support (N,)` summed inlier weight."""
    points: np.ndarray
    inliers: np.ndarray
    error: np.ndarray
    support: np.ndarray


def camera_centres(P: np.ndarray) -> np.ndarray:
    """(V, 3) centres of cameras with projection matrices P (V, 3, 4)."""
    return -np.linalg.solve(P[:, :, :3], P[:, :, 3:])[..., 0]


def pair_parallax_sin2(centres: np.ndarray, X: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """sin^2 of the angle at points X (..., 3) between the rays from camera centres a and b (index arrays
    broadcast against X's leading dims); NaN where X is."""
    da = X - centres[a]
    db = X - centres[b]
    dot = (da * db).sum(-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return 1.0 - dot * dot / ((da * da).sum(-1) * (db * db).sum(-1))


def metric_reprojection_error(P: np.ndarray, focal: np.ndarray, X: np.ndarray, uv: np.ndarray
                              ) -> tuple[np.ndarray, np.ndarray]:
    """(..., V) pixel error times depth / focal (metres), and (..., V) depth; X (..., 3), uv (..., V, 2)."""
    proj, depth = project(P, X)
    err = np.linalg.norm(proj - uv, axis=-1) * np.abs(depth) / focal
    return err, depth


def triangulate_robust(P: np.ndarray, focal: np.ndarray, uv: np.ndarray, w: np.ndarray,
                       config: TriangulationConfig = TriangulationConfig(),
                       prior: np.ndarray | None = None) -> Triangulation:
    """RANSAC over view pairs, then weighted DLT on the inliers.

    Two views always agree with their own triangulation, so when wrong detections leave two competing
    pairs, a `prior` position (e.g. the tracked joint of the last frame) breaks the tie: a hypothesis at
    distance d gets `prior_vote * max(0, 1 - d / prior_radius)` extra support.

    Args:
        P: (V, 3, 4) undistorted projection matrices; focal: (V,) mean focal lengths in pixels.
        uv: (N, V, 2) undistorted pixels (NaN where unseen); w: (N, V) confidences.
        prior: (N, 3) expected positions, NaN where none.
    """
    N, V = w.shape
    w = np.where(np.isfinite(uv).all(-1) & (w >= config.min_weight), w, 0.0)
    valid = w > 0
    pairs = np.array(list(combinations(range(V), 2)), dtype=np.int64) if V >= 2 else np.zeros((0, 2), int)
    if len(pairs) == 0 or N == 0:
        return Triangulation(np.full((N, 3), np.nan), np.zeros((N, V), bool), np.full(N, np.nan), np.zeros(N))
    # hypotheses: (N, C, 3)
    wp = w[:, pairs]                                                     # (N, C, 2)
    Xc = triangulate_dlt(P[pairs], uv[:, pairs], wp)
    err, depth = metric_reprojection_error(P, focal, Xc, uv[:, None])    # (N, C, V)
    inl = valid[:, None] & (err < config.inlier_threshold) & (depth > 0)
    score = np.where(inl, w[:, None], 0.0).sum(-1)
    if prior is not None:
        d = np.linalg.norm(Xc - prior[:, None], axis=-1)
        vote = config.prior_vote * np.clip(1.0 - d / config.prior_radius, 0.0, 1.0)
        score = score + np.where(np.isfinite(vote) & (score > 0), vote, 0.0)
    min_sin2 = np.sin(np.deg2rad(config.min_parallax_deg)) ** 2
    if min_sin2 > 0:
        centres = camera_centres(P)
        steep = pair_parallax_sin2(centres, Xc, pairs[None, :, 0], pairs[None, :, 1]) >= min_sin2   # (N, C)
        score = np.where(steep, score, -1.0)
    score = np.where(np.isfinite(Xc).all(-1), score, -1.0)
    best = np.argmax(score, axis=1)
    rows = np.arange(N)
    inliers = inl[rows, best] & (score[rows, best] > 0)[:, None]
    X = triangulate_dlt(P, uv, np.where(inliers, w, 0.0))
    err_f, depth_f = metric_reprojection_error(P, focal, X, uv)
    # the refit may move a point off an inlier; keep the set consistent with the final point
    inliers &= (err_f < 1.5 * config.inlier_threshold) & (depth_f > 0)
    enough = inliers.sum(-1) >= 2
    if min_sin2 > 0:                   # the final inliers must still hold a pair with enough parallax
        ok = np.where(inliers[:, pairs[:, 0]] & inliers[:, pairs[:, 1]],
                      pair_parallax_sin2(centres, X[:, None], pairs[None, :, 0], pairs[None, :, 1]), 0.0)
        enough &= np.nan_to_num(ok).max(-1) >= min_sin2
        inliers &= enough[:, None]
    X = np.where(enough[:, None], X, np.nan)
    with np.errstate(invalid="ignore"):
        mean_err = np.where(inliers, err_f, 0.0).sum(-1) / np.maximum(inliers.sum(-1), 1)
    return Triangulation(points=X, inliers=inliers, error=np.where(inliers.any(-1), mean_err, np.nan),
                         support=np.where(inliers, w, 0.0).sum(-1))


def ray_distances(origins_a: np.ndarray, dirs_a: np.ndarray, origins_b: np.ndarray, dirs_b: np.ndarray
                  ) -> np.ndarray:
    """Closest distance between rays (..., 3) a and b (unit directions); inf when the closest points lie
    behind either camera, so that mismatched joints never look consistent."""
    w0 = origins_a - origins_b
    b = np.sum(dirs_a * dirs_b, -1)
    d = np.sum(dirs_a * w0, -1)
    e = np.sum(dirs_b * w0, -1)
    denom = np.maximum(1.0 - b * b, 1e-9)
    s = (b * e - d) / denom
    t = (e - b * d) / denom
    gap = np.linalg.norm(w0 + s[..., None] * dirs_a - t[..., None] * dirs_b, axis=-1)
    return np.where((s > 0) & (t > 0), gap, np.inf)
