"""Triangulation where the views fix a point only partly: the track's prior fills the direction they miss.

Two views whose rays meet at a small angle (opposite cameras with the point near their baseline, the
usual case once one camera of a sparse ring is lost) fix a point across the rays to the detector's noise
but along them only to that noise over the sine of the angle: with the real detector's ~3 cm, ten degrees
leave ~20 cm along the baseline. `triangulate_robust` then either refuses the point (under
`min_parallax_deg`) or returns it with that error, and a tracked joint drifts along the baseline frame
after frame. Here each point's views are turned into a 3x3 information matrix (metres at the point, each
view fixing the two directions across its ray); in the eigen-directions the views fix worse than
`weak_sigma` the track's prior (its joint in the last frames, `sigma` growing with its age) is added as
a Gaussian measurement and the point is solved again (a MAP estimate). Directions the views fix well are
left to them, so a well-seen point is unchanged and a moving joint does not lag behind its prior. A weak
point whose views, with the prior, do not agree (a wrong detection two views cannot outvote) is dropped:
the tracker holds the joint and the clean-up fills it. Points the triangulation refused are left to the
clean-up as before: giving them the prior's position chained each frame's guess onto the next one's prior
and drifted further than filling them from the body (`init.completion`). Works for any rig: it only looks
at the rays each point has.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from avatarpose_core.init.triangulation import Triangulation, metric_reprojection_error


@dataclass(frozen=True)
class PriorFusionConfig:
    """Noise model (metres at the point) of the views and of the track's prior."""
    enabled: bool = True
    view_sigma: float = 0.03     # a detection of confidence 1, across its ray (the Shelf-calibrated detector)
    weak_sigma: float = 0.08     # directions the views fix worse than this take the prior
    prior_sigma: float = 0.04    # the prior measured in the last frame ...
    prior_growth: float = 0.04   # ... and this much more per frame it was not measured


def ray_directions(P: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """(..., V, 3) unit world directions of the rays through undistorted pixels uv (..., V, 2) of cameras
    with projection matrices P (V, 3, 4); NaN where uv is."""
    h = np.concatenate([uv, np.ones_like(uv[..., :1])], -1)
    d = np.einsum("vij,...vj->...vi", np.linalg.inv(P[:, :, :3]), h)
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def view_information(dirs: np.ndarray, weight: np.ndarray, sigma: float) -> np.ndarray:
    """(..., V, 3, 3) information (1 / m^2) of each view about the point: weight / sigma^2 across its ray."""
    d = np.nan_to_num(dirs)
    M = np.eye(3) - d[..., :, None] * d[..., None, :]
    return M * (weight / sigma ** 2)[..., None, None]


def fuse(H_views: np.ndarray, centres: np.ndarray, prior: np.ndarray, prior_sigma: np.ndarray, weak_sigma: float
         ) -> tuple[np.ndarray, np.ndarray]:
    """MAP points (N, 3) from per-view information (N, V, 3, 3) about rays through `centres` (V, 3), the prior
    (N, 3) added in the directions the views fix worse than `weak_sigma`; and (N,) the share of the
    information about the weakest direction that the views hold (1: the prior was not needed)."""
    H = H_views.sum(1)                                                        # (N, 3, 3)
    b = np.einsum("nvij,vj->ni", H_views, centres)
    lam, U = np.linalg.eigh(H)
    weak = lam < 1.0 / weak_sigma ** 2                                        # (N, 3)
    prior_info = 1.0 / prior_sigma ** 2                                       # (N,)
    add = np.where(weak, prior_info[:, None], 0.0)
    L = np.einsum("nik,nk,njk->nij", U, add, U)
    X = np.linalg.solve(H + L + 1e-9 * np.eye(3), (b + np.einsum("nij,nj->ni", L, prior))[..., None])[..., 0]
    share = np.maximum(lam[:, 0], 0.0) / (np.maximum(lam[:, 0], 0.0) + add[:, 0])
    return X, np.where(weak[:, 0], share, 1.0)


def moved_with_body(prior: np.ndarray, points: np.ndarray, weak: np.ndarray, strong: np.ndarray,
                    person: np.ndarray | None) -> np.ndarray:
    """The priors (N, 3), those of the `weak` points shifted by the median move (prior to this frame's point)
    of the `strong` (well-fixed) points of the same person (`person` (N,) labels; at least three of them): a
    joint the views fix badly moves on with its body instead of staying where it was (a person walking
    along the baseline of the two cameras that see the joint)."""
    if person is None or not weak.any():
        return prior
    moved = prior.copy()
    for g in np.unique(person[weak]):
        ref = strong & (person == g)
        if ref.sum() >= 3:
            moved[weak & (person == g)] += np.median(points[ref] - prior[ref], axis=0)
    return moved


def fuse_track_prior(P: np.ndarray, focal: np.ndarray, uv: np.ndarray, w: np.ndarray, tri: Triangulation,
                     prior: np.ndarray, prior_age: np.ndarray, inlier_threshold: float, min_weight: float,
                     config: PriorFusionConfig = PriorFusionConfig(), person: np.ndarray | None = None
                     ) -> Triangulation:
    """`tri` (of `triangulate_robust` on the same P, uv, w) with weakly fixed points fused with their prior.

    Args:
        P: (V, 3, 4) undistorted projection matrices; focal: (V,); uv: (N, V, 2); w: (N, V) confidences.
        prior: (N, 3) expected positions (NaN: none); prior_age: (N,) frames since the prior was measured.
        inlier_threshold, min_weight: the triangulation's (metres at the point; lowest confidence used).
        person: (N,) which person each point belongs to (their priors move with their well-fixed points).
    Returns:
        a new Triangulation: weak points fused (their support kept: scaled down by the views' share of the
        weak direction, the SMPL fit leaned on filled neighbours instead and lost 1 mm with 8 cameras) or,
        where their views contradict the prior, dropped.
    """
    w = np.where(np.isfinite(uv).all(-1) & (w >= min_weight), w, 0.0)
    rows = np.nonzero(np.isfinite(tri.points).all(-1) & np.isfinite(prior).all(-1) & (tri.inliers.sum(-1) >= 2))[0]
    if not config.enabled or len(rows) == 0:
        return tri
    inl = tri.inliers[rows]
    centres = -np.linalg.solve(P[:, :, :3], P[:, :, 3:])[..., 0]
    sigma = config.prior_sigma + config.prior_growth * np.maximum(np.nan_to_num(prior_age[rows]), 0.0)
    H = view_information(ray_directions(P, np.where(inl[..., None], uv[rows], 0.0)), np.where(inl, w[rows], 0.0),
                         config.view_sigma)
    weak = fuse(H, centres, prior[rows], sigma, config.weak_sigma)[1] < 1.0
    if not weak.any():
        return tri
    is_weak, is_strong = np.zeros(len(prior), bool), np.zeros(len(prior), bool)
    is_weak[rows[weak]], is_strong[rows[~weak]] = True, True
    moved = moved_with_body(prior, tri.points, is_weak, is_strong, person)
    rows, H, sigma, inl = rows[weak], H[weak], sigma[weak], inl[weak]
    Xf, _ = fuse(H, centres, moved[rows], sigma, config.weak_sigma)
    e, depth = metric_reprojection_error(P, focal, Xf, uv[rows])
    agree = np.where(inl, (e < 1.5 * inlier_threshold) & (depth > 0), True).all(-1)
    X, inliers, err, sup = tri.points.copy(), tri.inliers.copy(), tri.error.copy(), tri.support.copy()
    r = rows[agree]
    X[r] = Xf[agree]
    err[r] = np.where(inl[agree], e[agree], 0.0).sum(-1) / np.maximum(inl[agree].sum(-1), 1)
    r = rows[~agree]                   # views that fix it badly and contradict the track: not trusted
    X[r], inliers[r], err[r], sup[r] = np.nan, False, np.nan, 0.0
    return Triangulation(points=X, inliers=inliers, error=err, support=sup)
