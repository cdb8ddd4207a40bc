"""Metrics on hand-made cases with known answers, and the published Shelf figures of the 4DA peer."""
import numpy as np
import pytest

from avatarpose_core.metrics import (
    SHELF_LIMBS, MetricsError, average_precision, evaluate_frames, group_by_frame, limb_correct,
    match_people, mpjpe_matrix, shelf_pcp)
from avatarpose_core.shared_data import SHARED_DATA

DATA = SHARED_DATA / "shelf_4da"
BONES = [(0, 1), (1, 2)]


def person(origin, n=3):
    """A straight 3-joint 'person' along x with 100 mm bones, starting at `origin`."""
    return np.array([[origin + 100.0 * k, 0.0, 0.0] for k in range(n)])


def test_mpjpe_matrix_and_absent_joints():
    gt = person(0.0)[None]
    pred = (person(0.0) + [0, 30.0, 0])[None]
    assert mpjpe_matrix(pred, gt)[0, 0] == pytest.approx(30.0)
    gt_absent = gt.copy()
    gt_absent[0, 2] = np.nan                      # absent GT joint ignored
    pred_bad = pred.copy()
    pred_bad[0, 2] = 1e6
    assert mpjpe_matrix(pred_bad, gt_absent)[0, 0] == pytest.approx(30.0)
    pred_missing = pred.copy()
    pred_missing[0, 0] = np.nan                   # a missing predicted joint is left out of MPJPE ...
    assert mpjpe_matrix(pred_missing, gt)[0, 0] == pytest.approx(30.0)
    pred_missing[0, 1] = np.nan                   # ... unless most of the person is missing
    assert np.isinf(mpjpe_matrix(pred_missing, gt)[0, 0])
    m = evaluate_frames([pred_missing[:, :]], [gt], BONES, pck_threshold=40.0)
    assert m.matched == 0 and m.pcp == 0.0
    one_missing = pred.copy()
    one_missing[0, 2] = np.nan
    m = evaluate_frames([one_missing], [gt], BONES, pck_threshold=40.0)
    assert m.matched == 1 and m.mpjpe == pytest.approx(30.0)
    assert m.pck == pytest.approx(2 / 3) and m.pcp == pytest.approx(0.5)   # the limb to the missing joint fails
    with pytest.raises(MetricsError, match="joints"):
        mpjpe_matrix(np.zeros((1, 4, 3)), gt)


def test_hungarian_matching_is_one_to_one_and_thresholded():
    gt = np.stack([person(0.0), person(1000.0)])
    # pred 0 is near GT 0; pred 1 is between, slightly nearer GT 0 too: greedy would give both to GT 0
    pred = np.stack([person(0.0) + [0, 10, 0], person(400.0)])
    pi, gi, err = match_people(pred, gt, threshold=700.0)
    assert gi.tolist() == [0, 1] and pi.tolist() == [0, 1]
    np.testing.assert_allclose(err, [10.0, 600.0])
    pi, gi, _ = match_people(pred, gt, threshold=500.0)     # the far pair is dropped
    assert gi.tolist() == [0] and pi.tolist() == [0]


def test_limb_correct_rule():
    gt = person(0.0)[None]
    pred = gt.copy()
    pred[0, 1, 1] = 100.0        # joint 1 off by 100: both limbs have mean endpoint error 50 = 0.5 x 100
    assert limb_correct(pred, gt, BONES, inclusive=True)[0].tolist() == [1.0, 1.0]
    assert limb_correct(pred, gt, BONES, inclusive=False)[0].tolist() == [0.0, 0.0]
    gt2 = gt.copy()
    gt2[0, 2] = np.nan
    assert np.isnan(limb_correct(pred, gt2, BONES)[0, 1])


def test_average_precision_voxelpose_ranking():
    # two GT; three predictions: a good one (score .9), a duplicate of the same GT (score .8), one for GT 1
    err = np.array([10.0, 12.0, 40.0])
    ids = np.array([0, 0, 1])
    scores = np.array([0.9, 0.8, 0.7])
    # ranks: TP, FP, TP -> precision 1, .5, .667 ; envelope 1, .667, .667 ; recall .5, .5, 1
    assert average_precision(err, scores, ids, 2, 50.0) == pytest.approx(0.5 * 1 + 0.5 * 2 / 3)
    assert average_precision(err, scores, ids, 2, 25.0) == pytest.approx(0.5)
    assert average_precision(err, scores, ids, 2, 5.0) == 0.0


def test_evaluate_frames_breakdowns():
    gt_f0 = np.stack([person(0.0), person(1000.0)])
    gt_f1 = person(0.0)[None]
    pred_f0 = np.stack([person(0.0) + [0, 20, 0], person(1000.0) + [0, 0, 40]])
    pred_f1 = np.zeros((0, 3, 3))                 # person 0 missed in frame 1
    m = evaluate_frames([pred_f0, pred_f1], [gt_f0, gt_f1], BONES, gt_ids=[[7, 8], [7]], pck_threshold=30.0)
    assert m.total_gt == 3 and m.matched == 2
    assert m.recall == pytest.approx(2 / 3)
    assert m.mpjpe == pytest.approx(30.0)
    np.testing.assert_allclose(m.per_joint_mpjpe, [30.0, 30.0, 30.0])
    assert m.per_person_mpjpe == {7: pytest.approx(20.0), 8: pytest.approx(40.0)}
    assert m.pck == pytest.approx(0.5)            # 3 of 6 matched joints under 30 mm
    assert m.pcp == pytest.approx(4 / 6)          # the missed person's two limbs count as wrong
    assert m.per_person_pcp == {7: pytest.approx(0.5), 8: pytest.approx(1.0)}
    assert m.ap[50.0] == pytest.approx(2 / 3)     # both predictions are TPs, recall 2/3 at precision 1
    assert m.ap[25.0] == pytest.approx(1 / 3)


def test_shelf_pcp_torso_and_missing_actor():
    gt = np.full((2, 2, 14, 3), np.nan)
    body = np.random.default_rng(0).normal(scale=300.0, size=(14, 3))
    gt[0, 0] = gt[0, 1] = body
    gt[1, 0] = body + 2000.0                      # actor 1 present only in frame 0, never predicted
    pred0 = body[None].copy()
    pred0[0, 13] += 2000.0                        # head top wrong: head part fails, still matched
    r = shelf_pcp([pred0, body[None]], gt, evaluated=(0,))
    assert r.per_part[0, 8] == pytest.approx(50.0) and r.per_part[0, 9] == 100.0
    assert r.per_actor[0] == pytest.approx(95.0)
    assert r.per_actor[1] == 0.0                  # the nearest prediction is 2 m away: all parts wrong
    assert r.recall == pytest.approx(2 / 3)


@pytest.mark.skipif(not DATA.exists(), reason="shared Shelf data (../shared/data/shelf_4da) not present")
def test_shelf_peer_4da_scores_as_published():
    pred = np.load(DATA / "pred_4DA_shelf14_mm.npz")
    gt = np.load(DATA / "shelf_gt_frames300_600_mm.npz")
    r = shelf_pcp(group_by_frame(pred["joints"], pred["frame"], gt["frames"]), gt["gt"])
    np.testing.assert_allclose(np.round(r.per_actor[:3], 2), [99.64, 96.22, 97.89])
    assert round(r.average, 2) == 97.92
    assert r.recall == 1.0
