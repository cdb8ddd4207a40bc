"""Weighted DLT and RANSAC triangulation on synthetic cameras with known answers."""
import numpy as np

from avatarpose_core.init.association import ViewGeometry
from avatarpose_core.init.triangulation import (
    ray_distances, triangulate_dlt, triangulate_robust)

from .rig import body25, observe, ring


def stacked(cams, X, rng=None, noise=0.0):
    uv = np.stack([observe(c, X) for c in cams], axis=1)          # (J, V, 3)
    if noise:
        uv[..., :2] += rng.normal(scale=noise, size=uv[..., :2].shape)
    return uv


def test_dlt_exact_and_weighted():
    cams = ring(4)
    geom = ViewGeometry.from_cameras(cams)
    X = body25((0.3, -0.2), 0.4)
    uv = stacked(cams, X)
    np.testing.assert_allclose(triangulate_dlt(geom.P, uv[..., :2], uv[..., 2]), X, atol=1e-9)
    # a view with weight zero is ignored even if its pixels are garbage
    bad = uv.copy()
    bad[:, 2, :2] += 200.0
    w = np.ones((25, 4))
    w[:, 2] = 0.0
    np.testing.assert_allclose(triangulate_dlt(geom.P, bad[..., :2], w), X, atol=1e-9)
    # one view only: not triangulable
    w1 = np.zeros((25, 4))
    w1[:, 0] = 1.0
    assert np.isnan(triangulate_dlt(geom.P, uv[..., :2], w1)).all()


def test_ransac_rejects_an_outlier_view():
    rng = np.random.default_rng(1)
    cams = ring(5)
    geom = ViewGeometry.from_cameras(cams)
    X = body25((0.0, 0.5), -0.3)
    uv = stacked(cams, X, rng, noise=0.5)
    uv[:, 1, :2] += 60.0                                          # view 1 wrong for every joint
    plain = triangulate_dlt(geom.P, uv[..., :2], uv[..., 2])
    tri = triangulate_robust(geom.P, geom.focal, uv[..., :2], uv[..., 2])
    err_plain = np.linalg.norm(plain - X, axis=1).mean()
    err_robust = np.linalg.norm(tri.points - X, axis=1).mean()
    assert err_plain > 0.03 and err_robust < 0.005
    assert not tri.inliers[:, 1].any() and tri.inliers[:, [0, 2, 3, 4]].all()
    assert np.all(tri.error < 0.01)


def test_robust_handles_missing_and_nan():
    cams = ring(3)
    geom = ViewGeometry.from_cameras(cams)
    X = body25()
    uv = stacked(cams, X)
    uv[0, :2, :2] = np.nan                                         # nose seen by one view only
    uv[1, 0, 2] = 0.0                                              # neck: one view has no confidence
    tri = triangulate_robust(geom.P, geom.focal, uv[..., :2], uv[..., 2])
    assert np.isnan(tri.points[0]).all()
    np.testing.assert_allclose(tri.points[1], X[1], atol=1e-6)
    assert tri.inliers[1].tolist() == [False, True, True]
    empty = triangulate_robust(geom.P, geom.focal, np.zeros((0, 3, 2)), np.zeros((0, 3)))
    assert empty.points.shape == (0, 3)


def test_ray_distances():
    o = np.zeros(3)
    d = np.array([1.0, 0, 0])
    o2 = np.array([2.0, -1.0, 0.3])
    d2 = np.array([0, 1.0, 0])
    assert abs(ray_distances(o, d, o2, d2) - 0.3) < 1e-12
    assert np.isinf(ray_distances(o, d, o2, -d2))                  # closest point behind camera 2


def test_prior_breaks_a_tie_between_two_consistent_pairs():
    cams = ring(4)
    geom = ViewGeometry.from_cameras(cams)
    X_true = np.array([[0.2, 0.1, 1.2]])
    X_wrong = np.array([[0.2, 0.1, 1.6]])          # what views 2 and 3 wrongly agree on
    uv = np.stack([observe(c, X_true)[0] for c in cams[:2]] + [observe(c, X_wrong)[0] for c in cams[2:]])[None]
    w = np.array([[0.8, 0.8, 0.85, 0.85]])           # the wrong pair is slightly more confident
    wrong = triangulate_robust(geom.P, geom.focal, uv[..., :2], w)
    np.testing.assert_allclose(wrong.points, X_wrong, atol=1e-6)
    right = triangulate_robust(geom.P, geom.focal, uv[..., :2], w, prior=X_true + 0.05)
    np.testing.assert_allclose(right.points, X_true, atol=1e-6)
    assert right.inliers.tolist() == [[True, True, False, False]]
