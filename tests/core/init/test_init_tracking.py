"""Cross-view association and tracking of several people on synthetic cameras with known 3D joints."""
import numpy as np

from avatarpose_core.init.association import AssociationConfig, Cluster, ViewGeometry, pair_costs
from avatarpose_core.init.sequence import TemporalConfig, clean_tracks, collect_tracks, reconstruct
from avatarpose_core.init.temporal import constant_bone_lengths, fill_gaps, smooth
from avatarpose_core.init.tracking import MultiPersonTracker, TrackerConfig

from .rig import body25, observe, ring


def scene(num_frames=20):
    """Per frame a dict name -> (25, 3) joints: A and B in contact (0.45 m apart, facing each other,
    walking together), C enters at frame 6 and leaves after frame 13."""
    people = []
    for f in range(num_frames):
        x = 0.02 * f
        frame = {"A": body25((x - 0.22, 0.0), -np.pi / 2), "B": body25((x + 0.23, 0.0), np.pi / 2)}
        if 6 <= f <= 13:
            frame["C"] = body25((-1.5, 1.2 - 0.05 * f), 0.0)
        people.append(frame)
    return people


def views_of(cams, frame, rng, only_view0=None, noise=1.0):
    views = []
    for v, cam in enumerate(cams):
        obs = [observe(cam, X) for X in frame.values()]
        if only_view0 is not None and v == 0:
            obs.append(observe(cam, only_view0))
        obs = [o for o in obs if (o[:, 2] > 0).sum() > 0]
        for o in obs:
            o[:, :2] += rng.normal(scale=noise, size=o[:, :2].shape)
        order = rng.permutation(len(obs))            # detectors list people in any order
        views.append(np.stack([obs[k] for k in order]) if obs else np.zeros((0, 25, 3)))
    return views


def test_pair_costs_separate_people():
    cams = ring(4)
    geom = ViewGeometry.from_cameras(cams)
    A, B = body25((-0.22, 0), -np.pi / 2), body25((0.23, 0), np.pi / 2)
    va = np.stack([observe(cams[0], A), observe(cams[0], B)])
    vb = np.stack([observe(cams[1], B), observe(cams[1], A)])
    c = pair_costs(geom, 0, 1, va, vb, AssociationConfig())
    assert c[0, 1] < 1e-6 and c[1, 0] < 1e-6
    assert c[0, 0] > 0.05 and c[1, 1] > 0.05        # in contact, wrong pairs still cost centimetres


def test_tracks_people_in_contact_entering_and_leaving():
    rng = np.random.default_rng(0)
    cams = ring(4)
    geom = ViewGeometry.from_cameras(cams)
    frames = scene()
    lonely = body25((2.0, -2.0), 0.0)                    # seen by view 0 only: must not become a person
    tracker = MultiPersonTracker(geom, 25, TrackerConfig(max_missed=2))
    estimates = [tracker.step(f, views_of(cams, fr, rng, only_view0=lonely)) for f, fr in enumerate(frames)]
    ids_of = {}
    for f, (fr, est) in enumerate(zip(frames, estimates)):
        assert len(est) == len(fr), f"frame {f}: {len(est)} people for {len(fr)}"
        for name, X in fr.items():
            errs = [np.nanmean(np.linalg.norm(e.joints - X, axis=1)) for e in est]
            k = int(np.argmin(errs))
            assert errs[k] < 0.01, f"frame {f} person {name}: {errs[k]:.3f} m"
            ids_of.setdefault(name, set()).add(est[k].track_id)
    assert all(len(ids) == 1 for ids in ids_of.values()), ids_of      # persistent ids
    assert len(set.union(*ids_of.values())) == 3
    # C left after frame 13 and its track was dropped after max_missed frames
    assert len(tracker.tracks) == 2


def test_gap_is_filled_and_track_keeps_its_id():
    rng = np.random.default_rng(2)
    cams = ring(4)
    geom = ViewGeometry.from_cameras(cams)
    frames = scene(12)
    per_frame = [views_of(cams, fr, rng) for fr in frames]
    per_frame[5] = [np.zeros((0, 25, 3)) for _ in cams]                # nobody detected in frame 5
    seq = reconstruct(geom, per_frame, 25, TrackerConfig(), TemporalConfig(max_gap=3, sigma=0.0))
    assert len(seq.track_ids) == 3                                    # A, B, and C from frame 6
    assert seq.present[:, 5].sum() == 2 and not seq.present[2, :6].any()
    for name in ("A", "B"):
        truth = frames[5][name]
        err = min(np.linalg.norm(seq.joints[t, 5] - truth, axis=1).mean() for t in range(2))
        assert err < 0.01                                             # interpolated between frames 4 and 6


def test_empty_and_single_view_input():
    cams = ring(3)
    geom = ViewGeometry.from_cameras(cams)
    tracker = MultiPersonTracker(geom, 25)
    assert tracker.step(0, [np.zeros((0, 25, 3))] * 3) == []
    one = observe(cams[1], body25())
    assert tracker.step(1, [np.zeros((0, 25, 3)), one[None], np.zeros((0, 25, 3))]) == []
    seq = collect_tracks([[], []], 25)
    assert seq.joints.shape == (0, 2, 25, 3) and clean_tracks(seq).joints.shape == (0, 2, 25, 3)


def test_fill_gaps_and_smooth():
    x = np.array([0.0, np.nan, np.nan, 3.0, np.nan, np.nan, np.nan, np.nan, 8.0, np.nan])
    np.testing.assert_allclose(fill_gaps(x, 2)[:4], [0, 1, 2, 3])
    assert np.isnan(fill_gaps(x, 2)[4:8]).all() and np.isnan(fill_gaps(x, 10)[9])
    line = np.arange(10.0)
    np.testing.assert_allclose(smooth(line, 1.0)[3:7], line[3:7], atol=1e-9)   # linear data unchanged inside
    noisy = np.where(np.arange(10) % 2, 1.0, -1.0)
    assert np.abs(smooth(noisy, 2.0)[3:7]).max() < 0.2
    assert np.isnan(smooth(x, 1.0)[1]) and np.isfinite(smooth(x, 1.0)[0])


def test_ungrouped_candidates_complete_a_joint():
    cams = ring(4)
    geom = ViewGeometry.from_cameras(cams)
    X = body25((0.1, 0.2), 0.3)
    views = [observe(c, X)[None] for c in cams]
    for v in (1, 2):                                   # the grouping lost the right wrist in two views
        views[v][0, 4, 2] = 0.0
    candidates = [[np.zeros((0, 3)) for _ in range(25)] for _ in cams]
    for v in range(4):                                 # the detector found it, with a distractor
        candidates[v][4] = np.stack([observe(cams[v], X)[4], [10.0, 10.0, 0.9]])
    plain = MultiPersonTracker(geom, 25)._triangulate
    cluster = [Cluster(members={0: 0, 1: 0, 2: 0, 3: 0})]
    _, _, inl = plain(cluster, views)
    assert inl[0, 4].tolist() == [True, False, False, True]
    Xc, _, inl = plain(cluster, views, candidates)
    assert inl[0, 4].all()
    np.testing.assert_allclose(Xc[0, 4], X[4], atol=1e-6)


def test_constant_bone_lengths_keep_directions():
    x = np.zeros((3, 3, 3))
    x[:, 1] = [[0.3, 0, 0], [0.0, 0.25, 0], [0.0, 0, 0.35]]       # parent-child lengths 0.3, 0.25, 0.35
    x[:, 2] = x[:, 1] + [0.2, 0, 0]
    x[1, 2] = np.nan                                                 # an unknown child stays unknown
    out, lengths = constant_bone_lengths(x, ((0, 1), (1, 2)))
    child_len = np.median([0.2, np.hypot(0.2, 0.05)])                # measured from the corrected parents
    np.testing.assert_allclose(lengths, [0.3, child_len])
    np.testing.assert_allclose(np.linalg.norm(out[:, 1], axis=-1), 0.3)
    np.testing.assert_allclose(out[2, 1], [0, 0, 0.3])               # direction kept, length fixed
    towards = np.array([0.2, 0, 0.05]) / np.hypot(0.2, 0.05)         # from the moved parent to the child
    np.testing.assert_allclose(out[2, 2], [0, 0, 0.3] + towards * child_len)
    assert np.isnan(out[1, 2]).all()
    known, used = constant_bone_lengths(x, ((0, 1),), lengths=np.array([0.5]))
    assert used[0] == 0.5 and np.allclose(np.linalg.norm(known[:, 1], axis=-1), 0.5)
