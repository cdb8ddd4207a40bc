"""Cameras that come and go, late and changing calibration, no calibration yet (bags made here from the
sample bag, keypoints only, the "joints" preset: each test takes seconds)."""
from __future__ import annotations

import logging

import numpy as np
import pytest

from avatarpose_core.rosmsg import BagReader
from avatarpose_ros.config import RefinerConfig
from avatarpose_ros.pipeline import RefinerPipeline
from avatarpose_ros.transports.bag import run_bag

from ros_bagtools import keep, keypoints_only, rewrite_bag

CAMERAS = ["cam0", "cam1", "cam2", "cam3"]
FAST = RefinerConfig(preset="joints", window=2, stride=2)
LIVE = FAST.replace(cameras=CAMERAS, use_images=False, use_masks=False, camera_timeout=0.05)


def bag_stamps(bag_path, topic="/cam0/keypoints"):
    with BagReader(bag_path) as bag:
        return [s for _, _, s, _ in bag.messages([topic])]


def diagnostics(messages):
    """Each /diagnostics status as (level, message, {key: value})."""
    return [(st.level, st.message, {kv.key: kv.value for kv in st.values})
            for topic, msg in messages if topic == "/diagnostics" for st in msg.status]


def bag_diagnostics(bag_path):
    with BagReader(bag_path) as bag:
        return diagnostics((t, m) for t, _, _, m in bag.messages(["/diagnostics"]))


def live(sample_bag, config=LIVE, edit=keep):
    """The pipeline fed message by message in the bag's order, as the DDS transport feeds it, through
    `edit(topic, stamp, msg)`; returns it (finished) and everything it published."""
    out = []
    pipeline = RefinerPipeline(config, lambda topic, _t, _s, msg: out.append((topic, msg)), threaded=False,
                               keep_results=True)
    subscribed = pipeline.subscriptions()
    with BagReader(sample_bag) as bag:
        for topic, _, stamp, msg in bag.messages([t for t in subscribed if t in bag.topics]):
            for t, _, m in edit(topic, stamp, msg):
                pipeline.feed(t, m)
    pipeline.finish()
    return pipeline, out


def test_a_gap_in_one_camera_of_a_bag_loses_no_frame_and_the_gap_uses_three(sample_bag, tmp_path):
    stamps = bag_stamps(sample_bag)
    gap = stamps[5:11]  # the middle 40% of the 16 frames
    cut = rewrite_bag(sample_bag, tmp_path / "cut",
                      keypoints_only(lambda t, s, m: [] if t.startswith("/cam1/") and s in gap else keep(t, s, m)))
    run = run_bag(cut, tmp_path / "out", FAST, progress=False)
    assert [f.stamp_ns for f in run.results] == stamps
    assert all(len(f.people) == 2 for f in run.results)
    assert run.pipeline.stats.camera_events == [("cam1", "stopped", stamps[4]), ("cam1", "resumed", stamps[11])]
    assert run.pipeline.stats.stopped_cameras == {}
    assert any("camera cam1 back from stamp" in w for w in run.warnings)
    windows = [v for _, _, v in bag_diagnostics(run.output) if "window" in v]
    views = [int(n) for v in windows for n in v["views_per_frame"].split(",")]
    assert views == [4] * 5 + [3] * 6 + [4] * 5
    assert [v["active_cameras"] for v in windows[3:5]] == ["cam0,cam2,cam3"] * 2
    assert windows[0]["active_cameras"] == windows[-1]["active_cameras"] == "cam0,cam1,cam2,cam3"


def test_live_a_camera_that_stops_is_dropped_then_taken_back_when_it_resumes(sample_bag):
    stamps = bag_stamps(sample_bag)
    gap = stamps[5:11]
    pipeline, out = live(sample_bag, edit=lambda t, s, m: [] if t.startswith("/cam1/") and s in gap else keep(t, s, m))
    events = pipeline.stats.camera_events
    assert [(c, e) for c, e, _ in events] == [("cam1", "stopped"), ("cam1", "resumed")]
    assert events[0][2] == stamps[4] and events[1][2] == stamps[11]
    assert pipeline.active_cameras == CAMERAS and pipeline.stats.stopped_cameras == {}
    windows = [v for _, _, v in diagnostics(out) if "window" in v]
    views = dict(zip([f.stamp_ns for f in pipeline.results],
                     [int(n) for v in windows for n in v["views_per_frame"].split(",")]))
    assert [f.stamp_ns for f in pipeline.results] == stamps  # the frames waiting at the stop go out too
    assert [views[s] for s in stamps] == [4] * 5 + [3] * 6 + [4] * 5
    assert all(len(f.people) == 2 for f in pipeline.results)


def test_no_calibration_warns_says_so_in_diagnostics_and_waits_then_output_starts(sample_bag, caplog):
    stamps = bag_stamps(sample_bag)
    held = []

    def tf_static_late(topic, stamp, msg):  # /tf_static (the camera poses) only after frame 6's messages
        if topic == "/tf_static":
            held.append(msg)
            return []
        out = list(keep(topic, stamp, msg))
        if topic == "/cam3/keypoints" and stamp == stamps[6]:
            out += [("/tf_static", stamp, m) for m in held]
        return out

    with caplog.at_level(logging.WARNING):
        pipeline, out = live(sample_bag, config=LIVE.replace(window=4, stride=4), edit=tf_static_late)
    assert pipeline.stats.uncalibrated_frames == 7  # frame 6 is complete before /tf_static comes
    assert [f.stamp_ns for f in pipeline.results] == stamps[7:]
    assert all(len(f.people) == 2 for f in pipeline.results)
    dropped = [r.getMessage() for r in caplog.records if "none of its cameras is calibrated" in r.getMessage()]
    assert dropped and f"cam0, cam1, cam2, cam3: no /tf_static received yet, since the frame stamped {stamps[0]} ns" \
        in dropped[0]
    level, message, values = diagnostics(out)[0]  # before any window: what the refiner waits for
    assert level == 1 and message.startswith("waiting for calibration") and "cam2" in message
    assert values["uncalibrated_cameras"] == ",".join(f"{c}@{stamps[0]}" for c in CAMERAS)
    last = diagnostics(out)[-1][2]
    assert last["active_cameras"] == "cam0,cam1,cam2,cam3" and last["uncalibrated_frames"] == "7"


def test_a_camera_calibrated_late_is_used_from_then_on(sample_bag):
    stamps = bag_stamps(sample_bag)

    def cam3_info_late(topic, stamp, msg):  # cam3's camera_info only from frame 8 on
        return [] if topic == "/cam3/camera_info" and stamp < stamps[8] else keep(topic, stamp, msg)

    pipeline, out = live(sample_bag, config=LIVE.replace(window=4, stride=4), edit=cam3_info_late)
    assert [f.stamp_ns for f in pipeline.results] == stamps
    windows = [v for _, _, v in diagnostics(out) if "window" in v]
    assert [v["active_cameras"] for v in windows] == ["cam0,cam1,cam2"] * 2 + ["cam0,cam1,cam2,cam3"] * 2
    assert [int(n) for v in windows for n in v["views_per_frame"].split(",")] == [3] * 8 + [4] * 8
    initialiser = pipeline.stages[0]._initialiser
    assert initialiser.names == ["cam0", "cam1", "cam2", "cam3"]  # the initialiser took cam3 in
    assert all(len(f.people) == 2 for f in pipeline.results)


def scaled(msg, factor):
    """A CameraInfo (or keypoints) of the same camera at `factor` times the resolution."""
    if hasattr(msg, "k"):
        msg.width, msg.height = msg.width * factor, msg.height * factor
        msg.k = np.asarray(msg.k) * np.array([factor] * 3 + [1] + [factor] * 2 + [1] * 3)
        msg.p = np.asarray(msg.p) * np.array([factor] * 4 + [1] + [factor] * 3 + [1] * 4)
    else:
        msg.image_width, msg.image_height = msg.image_width * factor, msg.image_height * factor
        for person in msg.people:
            person.x = np.asarray(person.x) * factor
            person.y = np.asarray(person.y) * factor
    return msg


def test_a_changed_camera_info_applies_from_its_stamp_with_one_warning(sample_bag, tmp_path, caplog):
    stamps = bag_stamps(sample_bag)

    def cam0_doubles(topic, stamp, msg):  # from frame 8 cam0 runs at twice the resolution
        if topic in ("/cam0/camera_info", "/cam0/keypoints") and stamp >= stamps[8]:
            msg = scaled(msg, 2)
        yield topic, stamp, msg

    base = run_bag(rewrite_bag(sample_bag, tmp_path / "base", keypoints_only(keep)), tmp_path / "o1", FAST,
                   progress=False)
    with caplog.at_level(logging.WARNING):
        run = run_bag(rewrite_bag(sample_bag, tmp_path / "bad", keypoints_only(cam0_doubles)), tmp_path / "o2",
                      FAST, progress=False)
    changed = [r.getMessage() for r in caplog.records if "camera_info changed" in r.getMessage()]
    assert len(changed) == 1 and "cam0" in changed[0] and str(stamps[8]) in changed[0]
    assert "size 256x192 -> 512x384" in changed[0]
    assert [(c, s) for c, s, _ in run.pipeline.calibration.changes] == [("cam0", stamps[8])]
    assert [f.stamp_ns for f in run.results] == stamps
    for got, want in zip(run.results, base.results):  # the new intrinsics are used for the new keypoints
        a = {p.track_id: p.joints for p in got.people}
        b = {p.track_id: p.joints for p in want.people}
        assert a.keys() == b.keys() == {0, 1}
        for tid in a:
            assert np.nanmax(np.abs(a[tid] - b[tid])) < 0.01
    windows = [v for _, _, v in bag_diagnostics(run.output) if "window" in v]
    assert all(n == "4" for v in windows for n in v["views_per_frame"].split(","))


def test_a_camera_info_that_repeats_is_no_change(sample_bag):
    pipeline, _ = live(sample_bag)
    assert pipeline.calibration.changes == []
    assert all(len(h) == 1 for h in pipeline.calibration.infos.values())


@pytest.mark.parametrize("stamps_s,slop,expected", [
    ({"a": [0.0, 0.1], "b": [0.001, 0.1]}, 0.01, [{"a", "b"}, {"a", "b"}]),
    ({"a": [0.0, 0.1], "b": [0.1]}, 0.01, [{"a"}, {"a", "b"}]),   # b missing at 0: known, not late
    ({"a": [0.0, 0.005]}, 0.01, [{"a"}, {"a"}]),                   # one message per topic per instant
])
def test_instants_group_as_the_synchroniser_matches(stamps_s, slop, expected):
    from avatarpose_ros.timeline import Timeline, group_instants
    pairs = [(t, int(s * 1e9)) for t, ss in stamps_s.items() for s in ss]
    assert [set(i.members) for i in group_instants(pairs, slop)] == expected
    timeline = Timeline.from_stamps(pairs, slop)  # the compact form a bag replay uses
    assert [set(timeline.members(k)) for k in range(len(timeline))] == expected
    assert list(timeline.instant_stamp) == [i.stamp_ns for i in group_instants(pairs, slop)]


def test_live_a_gap_shorter_than_the_timeout_loses_no_frame(sample_bag):
    stamps = bag_stamps(sample_bag)
    gap = stamps[5:11]  # 0.2 s, under camera_timeout 0.5 s: cam1 is never dropped, its gap is known once it resumes
    pipeline, out = live(sample_bag, config=LIVE.replace(camera_timeout=0.5),
                         edit=lambda t, s, m: [] if t.startswith("/cam1/") and s in gap else keep(t, s, m))
    assert pipeline.stats.camera_events == []
    assert [f.stamp_ns for f in pipeline.results] == stamps
    views = [int(n) for _, _, v in diagnostics(out) if "window" in v for n in v["views_per_frame"].split(",")]
    assert views == [4] * 5 + [3] * 6 + [4] * 5


def test_decided_sets_wait_for_every_input_to_pass_the_instant():
    from avatarpose_ros.timeline import decided_sets
    ms = 1_000_000
    recent = {"a": [(0, "a0"), (33 * ms, "a1"), (66 * ms, "a2")], "b": [(0, "b0"), (66 * ms, "b2")],
              "c": [(0, "c0"), (33 * ms, "c1")]}
    topics = {"a": ["a"], "b": ["b"], "c": ["c"]}
    # b skipped 33 ms, but c has only sent up to 33 ms: it might still send a partner within the slop
    assert decided_sets(recent, topics, 0, 33 * ms, 0.01) == []
    # every input is at 66 ms or later: the 33 ms frame goes out without b; 66 ms waits
    assert decided_sets(recent, topics, 0, 66 * ms, 0.01) == [(33 * ms, {"a": "a1", "c": "c1"})]
    # an image lost (best effort) while its camera's keypoints came: the frame goes without that image
    recent = {"k": [(33 * ms, "k1"), (66 * ms, "k2")], "img": [(66 * ms, "i2")]}
    assert decided_sets(recent, {"a": ["k", "img"]}, 0, 66 * ms, 0.01) == [(33 * ms, {"k": "k1"})]


def test_a_bag_whose_tf_static_misses_every_camera_ends_with_the_reason_not_a_crash(sample_bag, tmp_path):
    def other_frames(topic, stamp, msg):  # /tf_static places frames no camera uses
        if topic == "/tf_static":
            for tf in msg.transforms:
                tf.child_frame_id = "not_" + tf.child_frame_id
        yield topic, stamp, msg

    run = run_bag(rewrite_bag(sample_bag, tmp_path / "bad", keypoints_only(other_frames)), tmp_path / "out", FAST,
                  progress=False)
    assert run.error is None and run.published == 0
    assert run.pipeline.stats.uncalibrated_frames == 16
    # each CameraInfo is refused on arrival (its frame is not connected to the world), which the warnings name
    assert any("cam0_optical_frame" in w and "is not connected to 'world'" in w for w in run.warnings)
    assert any(w.startswith("16 frames dropped: none of their cameras was calibrated") for w in run.warnings)
    level, message, values = bag_diagnostics(run.output)[0]
    assert level == 1 and message.startswith("waiting for calibration") and values["active_cameras"] == ""


def test_live_a_lost_image_costs_that_image_not_the_frame(sample_bag):
    stamps = bag_stamps(sample_bag)
    lost = {("/cam2/image_raw", stamps[7]), ("/cam0/image_raw", stamps[12])}  # best effort: dropped on the way
    pipeline, out = live(sample_bag, config=LIVE.replace(use_images=True, camera_timeout=0.5),
                         edit=lambda t, s, m: [] if (t, s) in lost else keep(t, s, m))
    assert [f.stamp_ns for f in pipeline.results] == stamps
    assert pipeline.stats.camera_events == [] and all(len(f.people) == 2 for f in pipeline.results)
    views = [int(n) for _, _, v in diagnostics(out) if "window" in v for n in v["views_per_frame"].split(",")]
    assert views == [4] * 16  # the view keeps its keypoints


def test_live_batched_delivery_per_topic_still_keeps_every_frame(sample_bag):
    """The DDS transport takes each reader's samples in turn: messages come grouped by topic (here four
    frames at a time), in stamp order per topic only."""
    stamps = bag_stamps(sample_bag)
    gap = set(stamps[5:11])
    out = []
    pipeline = RefinerPipeline(LIVE.replace(camera_timeout=0.5, window=4, stride=4),
                               lambda topic, _t, _s, msg: out.append((topic, msg)), threaded=False, keep_results=True)
    with BagReader(sample_bag) as bag:
        messages = [(t, s, m) for t, _, s, m in bag.messages([t for t in pipeline.subscriptions() if t in bag.topics])
                    if not (t.startswith("/cam1/") and s in gap)]
    batched = sorted(messages, key=lambda x: (x[0] != "/tf_static", stamps.index(x[1]) // 4, x[0], x[1]))
    for topic, _, msg in batched:
        pipeline.feed(topic, msg)
    pipeline.finish()
    assert [f.stamp_ns for f in pipeline.results] == stamps and pipeline.stats.out_of_order == 0
    views = [int(n) for _, _, v in diagnostics(out) if "window" in v for n in v["views_per_frame"].split(",")]
    assert views == [4] * 5 + [3] * 6 + [4] * 5
