"""Track identity: clutter does not become people, fragments of one person are stitched (online and offline)."""
from dataclasses import replace

import numpy as np

from avatarpose_core.init.association import ViewGeometry
from avatarpose_core.init.sequence import TemporalConfig, TrackedSequence, reconstruct
from avatarpose_core.init.stitching import StitchConfig, stitch_tracks
from avatarpose_core.init.tracking import MultiPersonTracker, TrackerConfig
from avatarpose_core.synth.clutter import phantom_detections, plan_phantoms
from avatarpose_core.synth.detector import DetectorNoise

from .rig import body25, observe, ring

NO_SMOOTHING = TemporalConfig(max_gap=3, sigma=0.0)


def walk(f: int) -> dict[str, np.ndarray]:
    """A walks along x at 2 cm per frame; B stands still 1.5 m away."""
    return {"A": body25((-1.0 + 0.02 * f, 0.0), 0.0), "B": body25((0.5, 1.5), np.pi)}


def detections(cams, people: dict, rng, noise=0.5):
    views = []
    for cam in cams:
        obs = [observe(cam, X) for X in people.values()]
        for o in obs:
            o[:, :2] += rng.normal(scale=noise, size=o[:, :2].shape)
        views.append(np.stack(obs) if obs else np.zeros((0, 25, 3)))
    return views


def ids_near(seq: TrackedSequence, truth: np.ndarray, f: int) -> set[int]:
    ids, joints = seq.frame_people(f)
    return {int(i) for i, X in zip(ids, joints) if np.nanmean(np.linalg.norm(X - truth, axis=-1)) < 0.05}


def test_injected_clutter_keeps_exactly_the_true_peoples_ids():
    rng = np.random.default_rng(0)
    cams = ring(4)
    geom = ViewGeometry.from_cameras(cams)
    noise = DetectorNoise.level("real")
    F = 30
    truth = [walk(f) for f in range(F)]
    # twice the Shelf-calibrated clutter (a fifth of the phantoms seen consistently by two views)
    heavy = replace(noise, clutter_rate=2 * noise.clutter_rate)
    phantoms = plan_phantoms(heavy, F, len(cams), 2, np.random.default_rng(1))
    assert sum(len(p.views) == 2 for p in phantoms) >= 3
    frames, spurious = [], 0
    for f in range(F):
        views = detections(cams, truth[f], rng)
        keypoints = np.stack(list(truth[f].values()))
        for v, cam in enumerate(cams):
            extra = [kp.as_array() for kp in phantom_detections(phantoms, f, v, cam, keypoints, "body25", heavy, rng)]
            for e in extra:
                e[:, 2] = np.where(np.isfinite(e[:, :2]).all(1), np.maximum(e[:, 2], 0.5), 0.0)
            spurious += len(extra)
            views[v] = np.concatenate([views[v], np.stack(extra)]) if extra else views[v]
        frames.append(views)
    assert spurious > F * len(cams)                     # more than one phantom per view and frame
    plain = MultiPersonTracker(geom, 25)
    made = {e.track_id for f, views in enumerate(frames) for e in plain.step(f, views)}
    assert len(made) > 2                                 # the clutter does make tentative tracks
    seq = reconstruct(geom, frames, 25, TrackerConfig(), NO_SMOOTHING, "body25")
    assert len(seq.track_ids) == 2, seq.track_ids
    for name in ("A", "B"):
        ids = set().union(*(ids_near(seq, truth[f][name], f) for f in range(F)))
        assert len(ids) == 1, (name, ids)


def test_a_person_lost_for_longer_than_max_missed_gets_the_same_id_back_online():
    rng = np.random.default_rng(3)
    cams = ring(4)
    tracker = MultiPersonTracker(ViewGeometry.from_cameras(cams), 25, TrackerConfig(max_missed=5))
    seen_ids = {"A": set(), "B": set()}
    for f in range(60):
        people = walk(f)
        if 20 <= f < 40:                                # A is not detected for 20 frames (4x max_missed)
            people = {"B": people["B"]}
        for e in tracker.step(f, detections(cams, people, rng)):
            for name, X in people.items():
                if np.nanmean(np.linalg.norm(e.joints - X, axis=-1)) < 0.05:
                    seen_ids[name].add(e.track_id)
    assert len(seen_ids["A"]) == 1 and len(seen_ids["B"]) == 1 and seen_ids["A"] != seen_ids["B"]
    assert tracker.confirmed_ids == seen_ids["A"] | seen_ids["B"]


def fragment(F: int, frames: range, start_x: float, scale: float = 1.0) -> np.ndarray:
    """(F, 25, 3) a person walking along x at 1 cm per frame during `frames` (NaN elsewhere)."""
    X = np.full((F, 25, 3), np.nan)
    for f in frames:
        X[f] = body25((start_x + 0.01 * f, 0.0), 0.0) * np.array([scale, scale, scale])
    return X


def sequence(*tracks: np.ndarray) -> TrackedSequence:
    joints = np.stack(tracks)
    present = np.isfinite(joints).all(-1).any(-1)
    return TrackedSequence(np.arange(len(tracks)), joints, present, present.astype(float))


def test_offline_stitching_joins_fragments_across_a_long_gap_and_only_those():
    F = 300
    a1 = fragment(F, range(0, 100), 0.0)
    a2 = fragment(F, range(200, 300), 0.0)              # the same walker, 100 frames later (1 m further)
    child = fragment(F, range(210, 300), 0.0)            # starts near a1's end position but is much smaller
    child[210:] *= np.array([0.6, 0.6, 0.6])
    child[210:] += a1[99] .mean(0) * np.array([0.4, 0.4, 0.0])
    far = fragment(F, range(105, 160), 3.0)              # somebody else, 3 m away
    out = stitch_tracks(sequence(a1, a2, child, far), StitchConfig())
    assert out.track_ids.tolist() == [0, 2, 3]
    assert out.present[0, :100].all() and out.present[0, 200:].all() and not out.present[0, 100:200].any()
    np.testing.assert_allclose(out.joints[0, 250], a2[250])


def test_stitched_fragments_keep_their_joints_support():
    """The per-joint support (summed inlier detection scores) goes with the joints it rated: the SMPL fit
    weighs joints by it, and a stitched track without it would weigh every joint as unmeasured."""
    F = 120
    first, later = fragment(F, range(0, 40), 0.0), fragment(F, range(80, 120), 0.0)
    seq = sequence(first, later)
    seq.joint_confidence = np.where(seq.present[..., None], np.array([2.5, 1.5])[:, None, None], 0.0) * np.ones(25)
    out = stitch_tracks(seq, StitchConfig())
    assert out.track_ids.tolist() == [0]
    assert (out.joint_confidence[0, :40] == 2.5).all() and (out.joint_confidence[0, 80:] == 1.5).all()
    assert (out.joint_confidence[0, 40:80] == 0).all()


def test_offline_stitching_drops_short_and_implausible_tracks():
    F = 50
    good = fragment(F, range(0, 50), 0.0)
    short = fragment(F, range(10, 13), 5.0)               # three frames
    giant = fragment(F, range(0, 50), -5.0, scale=3.0)    # limbs of over a metre
    out = stitch_tracks(sequence(good, short, giant), StitchConfig())
    assert out.track_ids.tolist() == [0]


def test_a_window_publishes_new_people_on_the_evidence_its_length_allows():
    rng = np.random.default_rng(5)
    cams = ring(4)
    tracker = MultiPersonTracker(ViewGeometry.from_cameras(cams), 25)
    newcomer = body25((0.0, -1.5), 0.0)
    for f in range(10):
        views = detections(cams, walk(f) if f < 8 else {**walk(f), "C": newcomer}, rng)
        if f >= 8:                                      # a two-view ghost appears with C
            ghost = body25((1.5, -1.0), 1.0)
            for v in (0, 1):
                views[v] = np.concatenate([views[v], observe(cams[v], ghost)[None]])
        est = tracker.step(f, views)
    c = next(e.track_id for e in est if np.linalg.norm(e.joints - newcomer, axis=-1).mean() < 0.05)
    assert c not in tracker.confirmed_ids                # 2 frames: not confirmed yet ...
    published = tracker.output_ids(9)
    assert c in published and len(published) == 3       # ... but every frame it had, it was seen well
    unpublished = [e for e in est if e.track_id not in published]
    assert [e.num_views for e in unpublished] == [2]       # the ghost: tracked, tentative, not published
    assert tracker.output_ids(10) == tracker.confirmed_ids   # not seen in a window's last frame: no doubt
