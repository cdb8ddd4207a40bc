"""Triangulation where the views fix a point only partly: the track's prior fills the direction they miss.

Two views whose rays meet at a small angle (opposite cameras with the point near their baseline, the
usual case once one camera of a sparse ring is lost) fix a point across the rays to the detector's noise
but along them only to that noise over the sine of the angle: with the real detector's ~3 cm, ten degrees
leave ~20 cm along the baseline. `triangulate_robust` then either refuses the point (under
`min_parallax_deg`) or returns it with that error, and the tracker, taking it as the next frame's prior,
drifted along the baseline frame after frame (hug, camera 4 of 4 lost: a shoulder 0.68 m off).

Here each triangulated point's inlier views give a 3x3 information matrix (metres at the point: a view of
confidence w fixes the two directions across its ray with variance `view_sigma`^2 / w). In the directions
it leaves worse than `weak_sigma`, the track's joint is added as a Gaussian measurement (`prior_sigma`,
growing by `prior_growth` per frame the joint went unmeasured), moved on by the median move of the person's
well-fixed joints (so a joint does not lag behind a person walking along the baseline), and the point is
solved again (a MAP estimate). Directions the views fix well are left to them: a well-seen point is not
touched. A weak point whose views, with the prior, no longer agree (over 1.5 x the inlier threshold: a
wrong detection two views cannot outvote) is dropped: the tracker holds the joint and the clean-up fills
it. Only confirmed tracks give a prior (a new track's wrong first frame pinned its joints in the next).
Points the triangulation refused are left to the clean-up: giving them the prior's position chained each
frame's guess onto the next one's prior and drifted further than filling them from the body
(`init.completion`). Works for any rig: it only looks at the rays each point has.

Effect, `python -m avatarpose_core.bench.init_synth --tables cameras` (hug, dance hold, CMU 18/19; 16 frames;
the 4-camera rig of an 8-camera ring, one camera lost from frame 8 on, each in turn; seed 0; one thread;
load ~1 from other work): SMPL fit (`smpl_fit_3d`) MPJPE with the loss / without it 1.137 -> 1.096 (worst
camera 1.302 -> 1.141, worst scene 1.417 -> 1.180, frames after the loss 1.235 -> 1.157); triangulated
1.161 -> 1.119. `weak_sigma` 0.08 gave 1.093 but Shelf PCP 97.85 (97.92 without); 0.16 gave 1.125.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from avatarpose_core.init.association import ViewGeometry
from avatarpose_core.init.triangulation import Triangulation, metric_reprojection_error


@dataclass(frozen=True)
class PriorFusionConfig:
    """Noise model (metres at the point) of the views and of the track's prior."""
    enabled: bool = True
    view_sigma: float = 0.03     # a detection of confidence 1, across its ray (the Shelf-calibrated detector)
    weak_sigma: float = 0.12     # directions the views fix worse than this take the prior
    prior_sigma: float = 0.04    # the prior measured in the last frame ...
    prior_growth: float = 0.04   # ... and this much more per frame it was not measured


def view_information(dirs: np.ndarray, information: np.ndarray) -> np.ndarray:
    """(..., V, 3, 3) information matrices of views with ray directions `dirs` (..., V, 3): `information`
    (..., V) (1 / m^2) in the two directions across each ray, none along it."""
    d = np.where(np.isfinite(dirs), dirs, 0.0)
    return (np.eye(3) - d[..., :, None] * d[..., None, :]) * information[..., None, None]


def weakly_fixed(H: np.ndarray, min_information: float) -> np.ndarray:
    """(N,) True where information H (N, 3, 3) is under `min_information` in some direction: where
    H - min_information * I is not positive definite (Sylvester's criterion: its leading minors). A few
    array operations; LAPACK's batched eigenvalues go matrix by matrix and cost ~1 ms per Shelf frame."""
    A = H - min_information * np.eye(3)
    m2 = A[:, 0, 0] * A[:, 1, 1] - A[:, 0, 1] * A[:, 1, 0]
    m3 = (A[:, 0, 0] * (A[:, 1, 1] * A[:, 2, 2] - A[:, 1, 2] * A[:, 2, 1])
          - A[:, 0, 1] * (A[:, 1, 0] * A[:, 2, 2] - A[:, 1, 2] * A[:, 2, 0])
          + A[:, 0, 2] * (A[:, 1, 0] * A[:, 2, 1] - A[:, 1, 1] * A[:, 2, 0]))
    return ~((A[:, 0, 0] > 0) & (m2 > 0) & (m3 > 0))


def fuse(H_views: np.ndarray, centres: np.ndarray, prior: np.ndarray, prior_sigma: np.ndarray, weak_sigma: float
         ) -> np.ndarray:
    """MAP points (N, 3) from per-view information (N, V, 3, 3) about rays through `centres` (V, 3), the prior
    (N, 3) added (standard deviation `prior_sigma` (N,)) in the directions the views fix worse than
    `weak_sigma`."""
    H = H_views.sum(1)                                                        # (N, 3, 3)
    b = np.einsum("nvij,vj->ni", H_views, centres)
    lam, U = np.linalg.eigh(H)
    add = np.where(lam < 1.0 / weak_sigma ** 2, (1.0 / prior_sigma ** 2)[:, None], 0.0)
    L = np.einsum("nik,nk,njk->nij", U, add, U)
    return np.linalg.solve(H + L + 1e-9 * np.eye(3), (b + np.einsum("nij,nj->ni", L, prior))[..., None])[..., 0]


def moved_with_body(prior: np.ndarray, points: np.ndarray, weak: np.ndarray, person: np.ndarray | None
                    ) -> np.ndarray:
    """(W, 3) the priors of the `weak` points, each shifted by the median move (prior to this frame's point)
    of the other (well-fixed) points of its person (`person` labels; at least three of them): a joint the
    views fix badly moves on with its body instead of staying where it was (a person walking along the
    baseline of the two cameras that see the joint). prior, points: (N, 3); weak, person: (N,)."""
    moved = prior[weak]
    if person is None:
        return moved
    groups, which = np.unique(person[weak], return_inverse=True)
    ref = ~weak & (person == groups[:, None])                                   # (G, N)
    count = ref.sum(1)
    ordered = np.sort(np.where(ref[..., None], points - prior, np.nan), axis=1)  # NaN last
    lo, hi = (np.maximum(count - 1, 0) // 2)[:, None, None], (count // 2)[:, None, None]
    median = 0.5 * (np.take_along_axis(ordered, np.broadcast_to(lo, (len(groups), 1, 3)), 1)
                    + np.take_along_axis(ordered, np.broadcast_to(hi, (len(groups), 1, 3)), 1))[:, 0]
    return moved + np.where((count >= 3)[:, None], median, 0.0)[which]


def fuse_track_prior(geometry: ViewGeometry, uv: np.ndarray, w: np.ndarray, tri: Triangulation,
                     prior: np.ndarray, prior_age: np.ndarray, inlier_threshold: float,
                     config: PriorFusionConfig = PriorFusionConfig(), person: np.ndarray | None = None
                     ) -> Triangulation:
    """`tri` (of `triangulate_robust` on the same P, uv, w) with weakly fixed points fused with their prior.

    Args:
        geometry: the cameras `tri` was triangulated with; uv: (N, V, 2) undistorted pixels; w: (N, V)
            confidences.
        prior: (N, 3) expected positions (NaN: none); prior_age: (N,) frames since the prior was measured.
        inlier_threshold: the triangulation's (metres at the point).
        person: (N,) which person each point belongs to (their priors move with their well-fixed points).
    Returns:
        a new Triangulation: weak points fused (their support kept: scaled down by the views' share of the
        weak direction, the SMPL fit leaned on filled neighbours instead and lost 1 mm with 8 cameras) or,
        where their views contradict the prior, dropped.
    """
    rows = np.nonzero(np.isfinite(tri.points[:, 0]) & np.isfinite(prior[:, 0]) & (tri.inliers.sum(-1) >= 2))[0]
    if not config.enabled or len(rows) == 0:
        return tri
    inl = tri.inliers[rows]                  # inlier views are valid: finite pixels and confidences
    w = np.where(inl, w[rows], 0.0) / config.view_sigma ** 2         # information across each ray (1 / m^2)
    d = geometry.rays(np.where(inl[..., None], uv[rows], 0.0))
    H = w.sum(-1)[:, None, None] * np.eye(3) - (w[..., None] * d).transpose(0, 2, 1) @ d
    weak = weakly_fixed(H, 1.0 / config.weak_sigma ** 2)
    if not weak.any():
        return tri
    moved = moved_with_body(prior[rows], tri.points[rows], weak, None if person is None else person[rows])
    rows, inl = rows[weak], inl[weak]
    age = prior_age[rows]
    sigma = config.prior_sigma + config.prior_growth * np.maximum(np.where(np.isfinite(age), age, 0.0), 0.0)
    Xf = fuse(view_information(d[weak], w[weak]), geometry.centers, moved, sigma, config.weak_sigma)
    e, depth = metric_reprojection_error(geometry.P, geometry.focal, Xf, uv[rows])
    agree = np.where(inl, (e < 1.5 * inlier_threshold) & (depth > 0), True).all(-1)
    X, inliers, err, sup = tri.points.copy(), tri.inliers.copy(), tri.error.copy(), tri.support.copy()
    r = rows[agree]
    X[r] = Xf[agree]
    err[r] = np.where(inl[agree], e[agree], 0.0).sum(-1) / np.maximum(inl[agree].sum(-1), 1)
    r = rows[~agree]                   # views that fix it badly and contradict the track: not trusted
    X[r], inliers[r], err[r], sup[r] = np.nan, False, np.nan, 0.0
    return Triangulation(points=X, inliers=inliers, error=err, support=sup)
