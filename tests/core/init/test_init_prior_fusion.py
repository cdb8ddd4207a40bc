"""The track's prior fixes what two nearly opposite views leave open (`init.prior_fusion`)."""
import numpy as np

from avatarpose_core.init.association import ViewGeometry
from avatarpose_core.init.prior_fusion import PriorFusionConfig, fuse_track_prior, weakly_fixed
from avatarpose_core.init.tracking import MultiPersonTracker, TrackerConfig
from avatarpose_core.init.triangulation import TriangulationConfig, triangulate_robust

from .rig import body25, observe, ring

#: 4 cameras 90 degrees apart at joint height: a joint near the line of two opposite ones is fixed badly
CAMS = ring(4, radius=5.0, height=1.2)
GEOM = ViewGeometry.from_cameras(CAMS)
CFG = TriangulationConfig(min_parallax_deg=5.0)


def two_opposite_views(X, rng, noise_px):
    """(N, 4, 2) pixels and (N, 4) weights of points X (N, 3) seen by cameras 0 and 2 only (opposite)."""
    uv = np.stack([observe(c, X)[:, :2] for c in CAMS], axis=1) + rng.normal(scale=noise_px, size=(len(X), 4, 2))
    w = np.zeros((len(X), 4))
    w[:, [0, 2]] = 0.9
    return uv, w


def fused(uv, w, prior, age=None):
    tri = triangulate_robust(GEOM.P, GEOM.focal, uv, w, CFG, prior)
    age = np.zeros(len(uv)) if age is None else age
    return tri, fuse_track_prior(GEOM, uv, w, tri, prior, age, CFG.inlier_threshold)


def test_weak_test_is_the_smallest_eigenvalue():
    A = np.random.default_rng(4).normal(size=(2000, 3, 3))
    H = A @ A.transpose(0, 2, 1)
    for t in (0.05, 0.3, 1.0):
        np.testing.assert_array_equal(weakly_fixed(H, t), np.linalg.eigvalsh(H)[:, 0] < t)


def test_opposite_pair_and_prior_fix_the_depth_along_the_baseline():
    rng = np.random.default_rng(0)
    X = np.column_stack([rng.uniform(-0.3, 0.3, 200), rng.uniform(0.25, 0.4, 200), np.full(200, 1.2)])
    uv, w = two_opposite_views(X, rng, noise_px=4.0)             # ~2.5 cm at the point, 6-9 degrees apart
    prior = X + rng.normal(scale=0.03, size=X.shape)             # the track, a frame ago
    tri, out = fused(uv, w, prior)
    ok = np.isfinite(out.points).all(-1)
    assert ok.mean() > 0.9                                       # finite: triangulated and kept
    err_views = np.linalg.norm(tri.points[ok] - X[ok], axis=-1)
    err_fused = np.linalg.norm(out.points[ok] - X[ok], axis=-1)
    assert np.median(err_views) > 0.12                           # the views alone: metres along the baseline
    assert np.median(err_fused) < 0.04 and np.percentile(err_fused, 90) < 0.07
    across = out.points[ok] - X[ok]
    assert np.median(np.abs(across[:, 2])) < 0.02                # across the rays the views still decide


def test_well_seen_points_are_left_to_the_views():
    rng = np.random.default_rng(1)
    X = body25((0.2, -0.1), 0.3)
    uv = np.stack([observe(c, X)[:, :2] for c in CAMS], axis=1) + rng.normal(scale=1.0, size=(25, 4, 2))
    w = np.full((25, 4), 0.9)
    tri, out = fused(uv, w, X + 0.15)                            # a prior far off changes nothing
    np.testing.assert_array_equal(out.points, tri.points)
    np.testing.assert_array_equal(out.support, tri.support)


def test_a_wrong_detection_the_pair_cannot_outvote_stays_near_or_is_dropped():
    X = np.array([[0.1, 0.1, 1.5]])
    uv, w = two_opposite_views(X, np.random.default_rng(2), noise_px=0.5)
    uv[:, 2, 1] += 20.0                  # 12 cm off: the pair "agrees" on a point a metre along its baseline
    tri, out = fused(uv, w, X + 0.02)
    assert np.linalg.norm(tri.points - X) > 0.5 and np.linalg.norm(out.points - X) < 0.1
    uv[:, 2, 0] += 20.0                  # off both ways: no point near the track explains both views
    tri, out = fused(uv, w, X + 0.02)
    assert np.linalg.norm(tri.points - X) > 1.0
    assert np.isnan(out.points).all() and not out.inliers.any() and out.support[0] == 0.0
    off = fuse_track_prior(GEOM, uv, w, tri, X, np.zeros(1), CFG.inlier_threshold,
                           PriorFusionConfig(enabled=False))
    assert off is tri


def walk(cams, frames, lose_from, rng, noise_px=4.0):
    """A person walking past; camera 3 lost from `lose_from` on; camera 1 never sees the left arm, so
    after the loss it is seen by the opposite cameras 0 and 2 only."""
    truth, stream = [], []
    for f in range(frames):
        X = body25((0.02 * f - 0.2, 0.3), 0.0)
        views = []
        for v, cam in enumerate(cams):
            o = observe(cam, X)
            o[:, :2] += rng.normal(scale=noise_px, size=(25, 2))
            if v == 1:
                o[[5, 6, 7], 2] = 0.0
            if v == 3 and f >= lose_from:
                views.append(np.zeros((0, 25, 3)))
                continue
            views.append(o[None])
        truth.append(X)
        stream.append(views)
    return np.array(truth), stream


def arm_error(config, lose_from=8, frames=24):
    """Mean error (m) of the left arm's triangulated joints after the loss, and the share of them found."""
    truth, stream = walk(CAMS, frames, lose_from, np.random.default_rng(3))
    tracker = MultiPersonTracker(GEOM, 25, config)
    errs, found = [], 0
    for f, views in enumerate(stream):
        people = tracker.step(f, views)
        if f >= lose_from and people:
            arm = people[0].joints[[5, 6, 7]]
            ok = np.isfinite(arm).all(-1)
            found += ok.sum()
            errs += list(np.linalg.norm(arm[ok] - truth[f, [5, 6, 7]][ok], axis=-1))
    return float(np.mean(errs)), found / (3 * (frames - lose_from))


def test_losing_a_camera_keeps_the_arm_on_its_track():
    base = TrackerConfig(triangulation=CFG)
    err_fused, found_fused = arm_error(base)
    err_plain, found_plain = arm_error(TrackerConfig(triangulation=CFG, prior_fusion=PriorFusionConfig(enabled=False)))
    assert found_fused > 0.9
    assert err_fused < 0.06 and err_fused < 0.5 * err_plain
