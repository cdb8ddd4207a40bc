"""Replaying the sample bag end to end: the output bag reads back with rosbags and with Foxglove's
mcap_ros2, every ground-truth person is found in every frame, and the transport loses nothing (the same
MPJPE as the core Initialiser run directly on the same capture)."""
from __future__ import annotations

import numpy as np
import pytest

from avatarpose_core.rosmsg import BagReader, people_from_msg, read_capture_bag
from avatarpose_ros.evaluation import score_against_ground_truth

OUTPUTS = {"/avatarpose/people", "/avatarpose/markers", "/diagnostics", "/tf", "/avatarpose/overlay"}


def test_replay_output_reads_back_with_rosbags(replay, sample_bag):
    assert replay.error is None and not replay.interrupted
    with BagReader(replay.output) as out, BagReader(sample_bag) as src:
        assert out.damage is None
        assert OUTPUTS <= set(out.topics)
        assert out.topics["/avatarpose/people"].count == src.topics["/cam0/keypoints"].count == 16
        assert out.topics["/avatarpose/people"].qos[0].reliability.name == "RELIABLE"
        in_stamps = [s for _, _, s, _ in src.messages(["/cam0/keypoints"])]
        people = [people_from_msg(m) for _, _, _, m in out.messages(["/avatarpose/people"])]
        assert [p.stamp_ns for p in people] == in_stamps  # stamped with the input stamps
        assert all(len(p.people) == 2 for p in people)
        assert {p.track_id for f in people for p in f.people} == {0, 1}  # ids kept through the sequence
        tf = [m for _, _, _, m in out.messages(["/tf"])]
        assert all(sorted(t.child_frame_id for t in m.transforms) == ["body_0", "body_1"] for m in tf)
        overlay = next(m for _, _, _, m in out.messages(["/avatarpose/overlay"]))
        assert (overlay.width, overlay.height, overlay.encoding) == (256, 192, "rgb8")
    assert replay.picture is not None and replay.picture.stat().st_size > 1000


def test_replay_output_reads_back_with_foxglove_mcap_ros2(replay):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    seen = {}
    with open(next(replay.output.glob("*.mcap")), "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for schema, channel, _, msg in reader.iter_decoded_messages():
            assert schema.encoding == "ros2msg" and channel.message_encoding == "cdr"
            seen.setdefault(channel.topic, []).append(msg)
    assert len(seen["/avatarpose/people"]) == 16
    person = seen["/avatarpose/people"][0].people[0]
    assert len(person.betas) == 10 and len(person.body_pose) == 69 and person.joint_set == "smpl24" and len(person.joints) == 24
    markers = seen["/avatarpose/markers"][0].markers
    assert markers[0].action == 3 and {m.ns for m in markers[1:]} == {"person_0", "person_1"}
    status = seen["/diagnostics"][0].status[0]
    assert {kv.key for kv in status.values} >= {"stage_init_ms", "latency_ms", "dropped_windows"}


def test_every_ground_truth_person_is_found_in_every_frame(replay):
    score = replay.scores["init"]
    assert score is not None and score.frames == 16 and score.gt_people == 32
    assert score.found == 32 and score.frames_all_found == 16
    assert score.mpjpe_m < 0.08


def test_transport_loses_nothing_against_the_core_initialiser(replay, sample_bag):
    from avatarpose_core.body import load_body_model
    from avatarpose_core.init.initialiser import InitConfig, Initialiser

    capture = read_capture_bag(sample_bag)  # rosmsg alone, no avatarpose_ros code
    cameras, frames, truth = capture.cameras, capture.frames, capture.ground_truth
    assert capture.damage is None
    body = load_body_model()
    direct = Initialiser(cameras, InitConfig(), body_model=body).process_window(frames)
    with BagReader(replay.output) as out:   # what a downstream consumer reads, not the in-memory results
        ours = {m.stamp_ns: people_from_msg(m.msg) for m in out.messages(["/avatarpose/people"])}
    assert sorted(ours) == [f.stamp_ns for f in direct]
    for frame in direct:  # the same joints per person (float64 Points in the message)
        mine = ours[frame.stamp_ns]
        assert [p.track_id for p in mine.people] == [p.track_id for p in frame.people]
        np.testing.assert_allclose(mine.joints_array(), frame.joints_array(), atol=1e-9)
        assert np.isfinite(mine.joints_array()).all()               # every joint filled ...
        for got, sent in zip(mine.people, frame.people):            # ... and rated, on the wire as float32
            np.testing.assert_allclose(got.joint_confidence, sent.joint_confidence, atol=1e-6)
    want = score_against_ground_truth(direct, truth, 1_000_000)
    read_back = score_against_ground_truth(list(ours.values()), truth, 1_000_000)
    assert read_back.mpjpe_m == pytest.approx(want.mpjpe_m, abs=1e-9)
    assert replay.scores["init"].mpjpe_m == pytest.approx(want.mpjpe_m, abs=1e-9)


def test_init_mpjpe_is_the_readme_figure(replay):
    """The README's sample-bag MPJPE (init stage, default preset, `refiner --bag`) holds within 1 mm."""
    import re
    from pathlib import Path

    readme = (Path(__file__).resolve().parents[2] / "README.md").read_text(encoding="utf-8")
    row = next(line for line in readme.splitlines() if line.startswith("| sample bag replay"))
    figure_mm = float(re.search(r"MPJPE ([0-9.]+) mm", row).group(1))
    assert replay.scores["init"].mpjpe_m * 1e3 == pytest.approx(figure_mm, abs=1.0)
