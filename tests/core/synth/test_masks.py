"""Mask degradation: small, boundary-local, reproducible errors."""
import cv2
import numpy as np

from avatarpose_core.synth.masks import MaskErrors, degrade_mask


def blob_mask():
    m = np.zeros((96, 128), np.uint8)
    cv2.ellipse(m, (50, 48), (18, 35), 0, 0, 360, 1, -1)
    cv2.ellipse(m, (80, 50), (15, 30), 10, 0, 360, 1, -1)
    return m.astype(bool)


def test_errors_stay_near_the_boundary_and_keep_the_shape():
    exact = blob_mask()
    noisy = degrade_mask(exact, np.random.default_rng(0), MaskErrors(holes=0, blobs=0))
    changed = noisy != exact
    assert changed.sum() > 20
    iou = (noisy & exact).sum() / (noisy | exact).sum()
    assert iou > 0.85
    inside = cv2.distanceTransform(exact.astype(np.uint8), cv2.DIST_L2, 3)
    outside = cv2.distanceTransform((~exact).astype(np.uint8), cv2.DIST_L2, 3)
    assert np.maximum(inside, outside)[changed].max() < 8  # boundary jitter only


def test_holes_and_blobs_appear_and_are_reproducible():
    exact = blob_mask()
    errors = MaskErrors(boundary_px=0.0, holes=3.0, blobs=3.0)
    a = degrade_mask(exact, np.random.default_rng(1), errors)
    b = degrade_mask(exact, np.random.default_rng(1), errors)
    np.testing.assert_array_equal(a, b)
    assert (exact & ~a).any() and (a & ~exact).any()
    assert not np.array_equal(a, degrade_mask(exact, np.random.default_rng(2), errors))


def test_empty_mask_stays_empty():
    empty = np.zeros((10, 12), bool)
    assert not degrade_mask(empty, np.random.default_rng(0)).any()


def test_scene_mask_errors_change_the_union_mask_only(body_model, pair_motion):
    from avatarpose_core.synth.scene import SceneConfig, make_scene
    cfg = dict(cameras=2, frames=1, width=96, height=72, image_noise=0.0, detector_noise="clean")
    exact = make_scene(SceneConfig(**cfg), body_model=body_model, motion=pair_motion)
    noisy = make_scene(SceneConfig(**cfg, mask_errors=True), body_model=body_model, motion=pair_motion)
    for name in exact.cameras:
        e, n = exact.frames[0].views[name], noisy.frames[0].views[name]
        np.testing.assert_array_equal(e.image, n.image)
        np.testing.assert_array_equal(exact.instance[0][name], noisy.instance[0][name])
        assert (e.mask != n.mask).any()
        np.testing.assert_array_equal(e.mask == 255, exact.instance[0][name] >= 0)
