"""Shelf-14 from BODY_25 / COCO-17: the limb joints map one to one, the head follows the documented rules."""
import numpy as np
import pytest

from avatarpose_core.init.errors import InitError
from avatarpose_core.init.skeletons import to_shelf14

from .rig import body25


def test_body25_limbs_and_head_rules():
    X = body25()                                   # faces +y, Z up
    s = to_shelf14(X, "body25", "ears")
    np.testing.assert_array_equal(s[0], X[11])     # R-Ankle
    np.testing.assert_array_equal(s[11], X[7])     # L-Wrist
    shoulders, ears = 0.5 * (X[2] + X[5]), 0.5 * (X[17] + X[18])
    np.testing.assert_allclose(s[12], 0.5 * (shoulders + ears))
    # Top-Head: 0.145 m up and 0.125 m along the facing direction (+y here) from Bottom-Head
    np.testing.assert_allclose(s[13] - s[12], [0.0, 0.125, 0.145], atol=1e-9)
    n = to_shelf14(X, "body25", "nose")
    np.testing.assert_allclose(n[12], shoulders + 0.5 * (X[0] - shoulders))
    np.testing.assert_allclose(n[13], shoulders + (X[0] - shoulders) * [0.75, 0.75, 1.5])
    batch = to_shelf14(np.stack([X, X]), "body25")
    assert batch.shape == (2, 14, 3)


def test_missing_ears_fall_back_to_the_nose_and_coco():
    X = body25()
    X[17:19] = np.nan
    s = to_shelf14(X, "body25", "ears")
    np.testing.assert_allclose(s[12:], to_shelf14(X, "body25", "nose")[12:])
    coco = X[[0, 16, 15, 18, 17, 5, 2, 6, 3, 7, 4, 12, 9, 13, 10, 14, 11]]    # BODY_25 -> COCO-17 order
    np.testing.assert_allclose(to_shelf14(coco, "coco17", "nose"), to_shelf14(X, "body25", "nose"))
    with pytest.raises(InitError, match="head rule"):
        to_shelf14(X, "body25", "hat")
    with pytest.raises(InitError, match="skeleton"):
        to_shelf14(X, "smpl24")
