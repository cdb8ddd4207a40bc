"""IDF1 and ID switches of 3D tracks against cases counted by hand (Ristani et al. 2016; CLEAR-MOT)."""
import numpy as np
import pytest

from avatarpose_core.identity_metrics import frames_from_actors, frames_from_stacked, identity_scores
from avatarpose_core.metrics import MetricsError


def person(x: float) -> np.ndarray:
    """A 3-joint 'skeleton' at x (mm)."""
    return np.array([[x, 0.0, 0.0], [x, 0.0, 500.0], [x, 0.0, 1000.0]])


def frames(*people_per_frame):
    return [(np.array([i for i, _ in f], dtype=np.int64), np.stack([person(x) for _, x in f]) if f
             else np.zeros((0, 3, 3))) for f in people_per_frame]


def test_a_fragmented_track_halves_idf1_and_switches_once():
    gt = frames(*[[(1, 0.0)]] * 4)
    # the same person under id 10 for two frames, then id 11: IDTP 2, IDFP 2, IDFN 2 -> 4 / 8
    pred = frames([(10, 5.0)], [(10, 5.0)], [(11, 5.0)], [(11, 5.0)])
    s = identity_scores(gt, pred)
    assert s.idf1 == pytest.approx(50.0) and s.id_switches == 1 and s.tracks == 2 and s.gt_ids == 1


def test_clutter_tracks_are_false_positives_and_far_predictions_do_not_match():
    gt = frames(*[[(1, 0.0)]] * 4)
    # id 10 follows the person; id 20 is 2 m away (no match under 500 mm): IDTP 4, IDFP 4, IDFN 0 -> 8 / 12
    pred = frames(*[[(10, 0.0), (20, 2000.0)]] * 4)
    s = identity_scores(gt, pred)
    assert s.idf1 == pytest.approx(100.0 * 8 / 12) and s.id_switches == 0
    assert s.idp == pytest.approx(50.0) and s.idr == pytest.approx(100.0)


def test_two_people_whose_ids_swap_halfway():
    # A at 0 mm and B at 1000 mm for 4 frames; the prediction exchanges their ids after frame 1.
    gt = frames(*[[(1, 0.0), (2, 1000.0)]] * 4)
    pred = frames([(7, 0.0), (8, 1000.0)], [(7, 0.0), (8, 1000.0)],
                  [(8, 0.0), (7, 1000.0)], [(8, 0.0), (7, 1000.0)])
    s = identity_scores(gt, pred)
    # best one-to-one id map keeps 2 of 4 frames per person: IDTP 4, IDFP 4, IDFN 4 -> 8 / 16
    assert s.idf1 == pytest.approx(50.0) and s.id_switches == 2


def test_stacked_and_actor_arrays_give_the_per_frame_people():
    gt = np.full((2, 3, 3, 3), np.nan)
    gt[0] = person(0.0)
    gt[1, 1:] = person(1000.0)
    g = frames_from_actors(gt)
    assert [list(ids) for ids, _ in g] == [[0], [0, 1], [0, 1]]
    joints = np.stack([person(0.0)] * 3)
    p = frames_from_stacked(joints, np.array([300, 301, 302]), np.array([4, 4, 4]), [300, 301, 302])
    assert identity_scores(g, p).idf1 == pytest.approx(100.0 * 6 / 8)
    with pytest.raises(MetricsError):
        identity_scores(g, p[:2])
