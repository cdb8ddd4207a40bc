"""The intake's checks on arrival (intake.py), through RefinerPipeline.feed_cdr: one camera's stamp leaping
ahead is refused without dropping the others, a whole rig's jump is followed, /tf_static and CameraInfo
that cannot be used are refused, and each kind of problem is warned about once and counted."""
from __future__ import annotations

import logging

import numpy as np
import pytest

from avatarpose_core.rosmsg import get_typestore
from avatarpose_ros.config import RefinerConfig
from avatarpose_ros.intake import Intake, ProblemLog
from avatarpose_ros.tools import mutations as M
from avatarpose_ros.tools.fuzz import load_clean, run_stream

SECOND = 10**9


@pytest.fixture(scope="module")
def capture(sample_bag):
    return load_clean(sample_bag, frames=6)


def _shifted(frame, shift):
    return [M.Wire(w.topic, w.msgtype, M.set_stamp(w.raw, w.stamp_ns + shift), w.stamp_ns + shift) for w in frame]


def test_one_camera_leaping_ahead_is_refused_and_the_others_go_on(capture):
    stream = list(capture.tf)
    for i, frame in enumerate(capture.frames):
        stream += frame
        if i == 2:
            kp = next(w for w in frame if w.topic == "/cam0/keypoints")
            stream.append(_shifted([kp], 60 * SECOND)[0])
    pipeline, _, _ = run_stream(stream, capture.cameras)
    assert pipeline.problems.counts == {"/cam0/keypoints: stamp jump": 1}
    assert pipeline.stats.stopped_cameras == {} and pipeline.active_cameras == capture.cameras
    assert [f.stamp_ns for f in pipeline.results] == capture.stamps
    assert all(len(f.people) == 2 for f in pipeline.results)


def test_a_whole_rig_jumping_ahead_is_followed_with_every_camera(capture):
    jump = 30 * SECOND
    stream = list(capture.tf) + [w for f in capture.frames[:3] for w in f]
    stream += [w for f in capture.frames[3:] for w in _shifted(f, jump)]
    pipeline, _, _ = run_stream(stream, capture.cameras)
    assert pipeline.stats.stopped_cameras == {}
    published = [f.stamp_ns for f in pipeline.results]
    assert published[:3] == capture.stamps[:3]
    assert published[-2:] == [s + jump for s in capture.stamps[-2:]]  # at most the first frame there is lost
    assert all(key.endswith("stamp jump") for key in pipeline.problems.counts)


def test_tf_static_that_cannot_be_used_is_refused_and_a_repeat_adds_nothing(capture):
    store, log = get_typestore(), ProblemLog()
    intake = Intake(log)
    ctx = type("Ctx", (), {"store": store})()
    good = store.deserialize_cdr(capture.tf[0].raw, M.TF)
    assert intake.tf_static(good, []) is True
    assert intake.tf_static(good, [good]) is False and not log.counts  # a repeat: nothing new, nothing wrong
    rng = np.random.default_rng(0)
    for fn, kind in ((M.nonfinite_tf, "bad"), (M.tf_second_parent, "bad"), (M.tf_changed, "changed"),
                     (M.tf_cycle, "bad")):
        bad = store.deserialize_cdr(fn(rng, capture.tf[0], ctx), M.TF)
        before = log.counts[f"/tf_static: {kind}"]
        assert intake.tf_static(bad, [good]) is False
        assert log.counts[f"/tf_static: {kind}"] == before + 1


def test_camera_info_that_no_transform_reaches_is_refused(capture):
    store, log = get_typestore(), ProblemLog()
    intake = Intake(log)
    ctx = type("Ctx", (), {"store": store})()
    tf = [store.deserialize_cdr(capture.tf[0].raw, M.TF)]
    wire = next(w for w in capture.frames[0] if w.topic == "/cam1/camera_info")
    good = store.deserialize_cdr(wire.raw, M.INFO)
    assert intake.camera_info("cam1", wire.topic, good, tf)
    bad = store.deserialize_cdr(M.unreachable_frame(np.random.default_rng(1), wire, ctx), M.INFO)
    assert intake.camera_info("cam1", wire.topic, bad, [])  # before any /tf_static it cannot be judged
    assert not intake.camera_info("cam1", wire.topic, bad, tf)
    assert log.counts == {"/cam1/camera_info: unreachable frame": 1}


def test_each_kind_is_warned_once_and_counted_every_time(caplog):
    log = ProblemLog()
    with caplog.at_level(logging.WARNING, logger="avatarpose_ros.intake"):
        for _ in range(3):
            log.report("/cam0/image_raw: decode", "topic /cam0/image_raw: bad")
            log.report("/cam1/keypoints: bad stamp", "topic /cam1/keypoints: bad stamp")
    assert [r.getMessage().split(" (shown once")[0] for r in caplog.records] == [
        "topic /cam0/image_raw: bad", "topic /cam1/keypoints: bad stamp"]
    assert log.counts == {"/cam0/image_raw: decode": 3, "/cam1/keypoints: bad stamp": 3} and log.total() == 6


def test_undecodable_bytes_and_bad_stamps_are_counted_in_diagnostics(capture):
    diagnostics = []
    from avatarpose_ros.pipeline import RefinerPipeline
    config = RefinerConfig(preset="joints", window=3, stride=3, cameras=capture.cameras)
    pipeline = RefinerPipeline(config, lambda topic, _t, _s, msg: diagnostics.append(msg) if topic == "/diagnostics" else None,
                               threaded=False, block=True)
    rng = np.random.default_rng(2)
    for w in capture.tf:
        pipeline.feed_cdr(w.topic, w.msgtype, w.raw)
    for frame in capture.frames:  # the bad ones first: the last window's diagnostics count all of them
        pipeline.feed_cdr("/cam2/image_raw", M.IMAGE, M.not_cdr(rng, frame[0], None))
        kp = next(w for w in frame if w.topic == "/cam3/keypoints")
        pipeline.feed_cdr(kp.topic, kp.msgtype, M.bad_stamp(rng, kp, None))
        for w in frame:
            pipeline.feed_cdr(w.topic, w.msgtype, w.raw)
    pipeline.finish()
    status = diagnostics[-1].status[0]
    values = {kv.key: kv.value for kv in status.values}
    assert values["bad_input"] == "12" and values["frames_total"] == "6"
    assert "/cam2/image_raw: undecodable x6" in status.message and "/cam3/keypoints: bad stamp x6" in status.message
