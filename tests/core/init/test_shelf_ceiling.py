"""The Shelf ceiling: the best PCP that triangulations of agreeing views can reach. It is the evidence that
issue 10's 98.3 target is out of reach of these detections, so it must be an upper bound that really
moves with the detections: exact detections reach 100, and an annotation that every view disagrees with
is not reachable."""
import numpy as np
import pytest

from avatarpose_core.bench import shelf_ceiling
from avatarpose_core.bench.shelf_ceiling import best_agreeing_point, limb_ceiling, nearest_candidates, view_subsets
from avatarpose_core.init.association import ViewGeometry
from avatarpose_core.init.openpose import DetectionFrame
from avatarpose_core.init.skeletons import to_shelf14
from avatarpose_core.init.triangulation import project
from avatarpose_core.shared_data import SHARED_DATA

from .rig import body25, ring

TAUS = (0.06, float("inf"))


def views_of(geometry: ViewGeometry, joints25: np.ndarray, shift: dict | None = None) -> list[DetectionFrame]:
    """Per view, a DetectionFrame holding the exact projection of each joint (score 0.9) and a far-off
    clutter candidate; `shift` {(view, joint): (du, dv)} moves a detection."""
    uv, _ = project(geometry.P, joints25)                                       # (25, V, 2)
    frames = []
    for v in range(len(geometry.P)):
        cands = []
        for j in range(25):
            d = np.array((shift or {}).get((v, j), (0.0, 0.0)))
            cands.append(np.array([[*(uv[j, v] + d), 0.9], [5.0, 5.0, 0.9]]))
        frames.append(DetectionFrame(candidates=cands, pafs=[]))
    return frames


@pytest.fixture
def geometry():
    return ViewGeometry.from_cameras(ring(4))


def test_exact_detections_reach_the_annotation(geometry):
    X = np.array([0.2, 0.1, 1.2])
    uv, w = nearest_candidates(geometry.P, [np.array([[*project(geometry.P[v:v + 1], X)[0][0], 0.8],
                                                       [3.0, 4.0, 0.9]]) for v in range(4)], X)
    assert (w == 0.8).all()                            # the clutter candidate is never the nearest
    best = best_agreeing_point(geometry.P, geometry.focal, uv, w, X, TAUS, view_subsets(4))
    np.testing.assert_allclose(best, np.broadcast_to(X, best.shape), atol=1e-6)


def test_a_view_that_disagrees_is_left_out_only_within_tau(geometry):
    X = np.array([0.0, 0.0, 1.0])
    uv, w = nearest_candidates(geometry.P, [np.array([[*project(geometry.P[v:v + 1], X)[0][0], 0.8]])
                                             for v in range(4)], X)
    uv[1] += 60.0                                      # ~0.4 m at 5 m: view 1 does not agree
    best = best_agreeing_point(geometry.P, geometry.focal, uv, w, X, TAUS, view_subsets(4))
    np.testing.assert_allclose(best[0], X, atol=1e-6)  # the three agreeing views, exact
    np.testing.assert_allclose(best[1], X, atol=1e-6)
    alone = np.array([0.0, 1.0, 0.0, 1.0])             # only views 1 and 3 saw it: they disagree
    best = best_agreeing_point(geometry.P, geometry.focal, uv, w * alone, X, TAUS, view_subsets(4))
    assert np.isnan(best[0]).all() and np.isfinite(best[1]).all()


def test_limbs_are_unreachable_when_every_view_disagrees_with_the_annotation(geometry):
    person = body25()
    gt = to_shelf14(person, "body25", "ears")[None, None]                   # (1 actor, 1 frame, 14, 3)
    correct, total = limb_ceiling(geometry.P, geometry.focal, [views_of(geometry, person)], gt, TAUS, (0,))
    assert total.tolist() == [1] and (correct == 1).all()
    # every view's left wrist detection 40 px off the annotation, each in its own direction: the views
    # agree with no point near the annotation, so within 0.06 m the forearm cannot be made correct
    shift = {(v, 7): 40.0 * np.array([np.cos(k), np.sin(k)]) for v, k in zip(range(4), (0.3, 1.9, 3.5, 5.1))}
    correct, _ = limb_ceiling(geometry.P, geometry.focal, [views_of(geometry, person, shift)], gt, TAUS, (0,))
    forearm = 7                                        # SHELF_LIMBS[7]: L-elbow -> L-wrist
    assert correct[0, 0, forearm] == 0 and correct[0, 0, :forearm].all()
    rows = shelf_ceiling.ceiling_table(correct, np.ones(1), TAUS)
    assert rows[0]["per_part"]["L-forearm"] == [0.0] and rows[0]["per_part"]["head"] == [100.0]
    assert rows[0]["average"] == 90.0 and rows[1]["tau_m"] is None


@pytest.mark.skipif(not (SHARED_DATA / "shelf_4da").exists(), reason="shared Shelf data not present")
def test_shelf_detections_cannot_reach_98_3(capsys):
    result = shelf_ceiling.main(["--taus", "0.06,0.12,inf"])
    strict, twice, anything = (row["average"] for row in result["ceilings"])
    assert strict == pytest.approx(98.19, abs=0.01) and twice == pytest.approx(98.28, abs=0.01)
    assert strict < twice < 98.3 < anything              # the target needs views that disagree by > 0.12 m
    assert result["ceilings"][0]["per_part"]["L-forearm"][1] == pytest.approx(59.46, abs=0.01)


def test_bad_taus_are_a_usage_error():
    with pytest.raises(SystemExit):
        shelf_ceiling.main(["--taus", "0.06,x"])
    with pytest.raises(SystemExit):
        shelf_ceiling.main(["--taus", "-1"])
