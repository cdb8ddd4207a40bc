"""Exit statuses a script can trust (avatarpose_ros.exits): each one from a real bag built here, with the
summary and the output bag's last /diagnostics naming what was lost."""
from __future__ import annotations

import shutil

import numpy as np
import pytest
from mcap.reader import make_reader

from avatarpose_core.rosmsg import BagReader, BagWriter
from avatarpose_ros.cli import main
from avatarpose_ros.exits import ExitStatus

from ros_bagtools import keep, keypoints_only, rechunk_zstd, rewrite_bag

FAST = ["--preset", "joints", "--window", "16", "--stride", "16", "--no-progress"]


def refiner(bag, out, capsys, *extra):
    status = main(["--bag", str(bag), "--out", str(out), *FAST, *extra])
    captured = capsys.readouterr()
    return status, captured.out, captured.err


def last_diagnostics(bag):
    with BagReader(bag) as reader:
        status = [m.status[0] for _, _, _, m in reader.messages(["/diagnostics"])][-1]
    return status, {kv.key: kv.value for kv in status.values}


def copy_of(sample_bag, tmp_path):
    bad = tmp_path / "bad"
    shutil.copytree(sample_bag, bad)
    return bad, next(bad.glob("*.mcap"))


def test_a_clean_run_exits_0(sample_bag, tmp_path, capsys):
    status, out, _ = refiner(sample_bag, tmp_path / "out", capsys)
    assert status == ExitStatus.OK == 0
    assert "exit status: 0 (ok" in out and "lost:" not in out
    diag, values = last_diagnostics(tmp_path / "out")
    assert diag.level == 0 and values["exit_status"] == "0" and values["lost_messages"] == "0"


def test_a_truncated_bag_exits_3_and_names_what_was_lost(sample_bag, tmp_path, capsys):
    bad, mcap = copy_of(sample_bag, tmp_path)
    mcap.write_bytes(mcap.read_bytes()[: int(mcap.stat().st_size * 0.6)])
    status, out, _ = refiner(bad, tmp_path / "out", capsys)
    assert status == ExitStatus.SALVAGED == 3
    assert "lost: input bag damaged" in out and "truncated" in out and "warning: input bag damaged" not in out
    assert any(line.startswith("  lost: ") and "/cam0/keypoints" in line and "of 16 messages unreadable" in line
               for line in out.splitlines())
    diag, values = last_diagnostics(tmp_path / "out")
    assert diag.level == 1 and values["exit_status"] == "3" and int(values["lost_messages"]) > 0
    assert "input bag damaged" in diag.message and "/cam0/keypoints: lost x" in diag.message


def test_a_corrupt_chunk_in_a_complete_bag_exits_3(sample_bag, tmp_path, capsys):
    bad, mcap = copy_of(sample_bag, tmp_path)
    with mcap.open("rb") as fh:
        chunk = make_reader(fh).get_summary().chunk_indexes[4]
    with mcap.open("r+b") as fh:  # garble the chunk's first record header: rosbags skips the whole chunk
        fh.seek(chunk.chunk_start_offset + 9)
        fh.write(bytes(64))
    status, out, _ = refiner(bad, tmp_path / "out", capsys)
    assert status == ExitStatus.SALVAGED
    assert "messages unreadable (damaged storage)" in out
    with BagReader(tmp_path / "out") as result:
        assert 0 < result.topics["/avatarpose/people"].count < 16  # the frames around the chunk are gone
    _, values = last_diagnostics(tmp_path / "out")
    assert values["exit_status"] == "3" and any("unreadable" in v for k, v in values.items() if k.startswith("lost "))


def test_a_compressed_chunk_that_does_not_decompress_loses_only_its_messages(sample_bag, tmp_path, capsys):
    bad, mcap = copy_of(sample_bag, tmp_path)
    rechunk_zstd(mcap)
    with mcap.open("rb") as fh:
        chunk = make_reader(fh).get_summary().chunk_indexes[5]
    with mcap.open("r+b") as fh:  # inside its compressed bytes: rosbags stops there, the stream reader goes on
        fh.seek(chunk.chunk_start_offset + chunk.chunk_length // 2)
        fh.write(b"\xff" * 256)
    status, out, _ = refiner(bad, tmp_path / "out", capsys)
    assert status == ExitStatus.SALVAGED and "messages unreadable (damaged storage)" in out
    with BagReader(tmp_path / "out") as result:
        # the chunk held about 1.5 frames' messages: those frames go out over the cameras that survived
        assert result.topics["/avatarpose/people"].count == 16


def test_dropped_messages_exit_3(sample_bag, tmp_path, capsys):
    def yuv(topic, stamp, msg):  # an encoding the refiner cannot use: cam1's images are dropped
        if topic == "/cam1/image_raw":
            msg.encoding = "yuv422"
        yield topic, stamp, msg

    status, out, _ = refiner(rewrite_bag(sample_bag, tmp_path / "bad", yuv), tmp_path / "out", capsys)
    assert status == ExitStatus.SALVAGED and "lost: topic /cam1/image_raw: unsupported image encoding" in out


def test_a_bag_without_keypoints_exits_4_and_writes_nothing(sample_bag, tmp_path, capsys):
    bad = rewrite_bag(sample_bag, tmp_path / "bad", lambda t, s, m: [] if t.endswith("/keypoints") else keep(t, s, m))
    status, _, err = refiner(bad, tmp_path / "out", capsys)
    assert status == ExitStatus.NOTHING_USABLE == 4
    assert "nothing usable in the input" in err and "no usable camera" in err and not (tmp_path / "out").exists()


def test_keypoint_topics_without_a_message_exit_4(sample_bag, tmp_path, capsys):
    with BagReader(sample_bag) as reader:
        topics = reader.topics
        kept = [(t, s, m) for t, _, s, m in reader.messages() if t in ("/tf_static",) or t.endswith("/camera_info")]
    with BagWriter(tmp_path / "bad") as writer:
        for name in topics:
            if name.endswith(("/keypoints", "/camera_info")) or name == "/tf_static":
                writer.add_topic(name, topics[name].msgtype)
        for topic, stamp, msg in kept:
            writer.write(topic, stamp, msg)
    status, out, _ = refiner(tmp_path / "bad", tmp_path / "out", capsys)
    assert status == ExitStatus.NOTHING_USABLE and "nothing usable" in out
    diag, values = last_diagnostics(tmp_path / "out")
    assert diag.level == 2 and values["exit_status"] == "4" and values["frames"] == "0"


def test_a_file_that_is_not_a_bag_exits_4(tmp_path, capsys):
    (tmp_path / "junk.mcap").write_bytes(np.random.default_rng(0).integers(0, 255, 4096, dtype=np.uint8).tobytes())
    status, _, err = refiner(tmp_path / "junk.mcap", tmp_path / "out", capsys)
    assert status == ExitStatus.NOTHING_USABLE and "junk.mcap" in err and not (tmp_path / "out").exists()


@pytest.mark.parametrize("case", ["input missing", "output exists", "bad config"])
def test_configuration_and_path_errors_exit_1(sample_bag, tmp_path, capsys, case):
    bag, extra = sample_bag, []
    if case == "input missing":
        bag = tmp_path / "absent"
    elif case == "output exists":
        (tmp_path / "out").mkdir()
    else:
        (tmp_path / "bad.yaml").write_text("window: [unclosed")
        extra = ["--config", str(tmp_path / "bad.yaml")]
    status, _, err = refiner(bag, tmp_path / "out", capsys, *extra)
    assert status == ExitStatus.ERROR == 1 and "refiner: error:" in err
    assert {"input missing": "absent", "output exists": "exists already", "bad config": "bad.yaml"}[case] in err


def test_a_crash_mid_run_exits_1(sample_bag, tmp_path, capsys):
    bag = rewrite_bag(sample_bag, tmp_path / "kp", keypoints_only(keep))
    status = main(["--bag", str(bag), "--out", str(tmp_path / "out"), "--no-progress",
                   "--body-model", str(tmp_path / "nope.npz")])
    out = capsys.readouterr().out
    assert status == ExitStatus.ERROR and "error:" in out and "nope.npz" in out
    diag, values = last_diagnostics(tmp_path / "out")
    assert diag.level == 2 and values["exit_status"] == "1"


def test_the_table_is_in_the_help_and_the_docs(capsys):
    from pathlib import Path
    with pytest.raises(SystemExit):
        main(["--help"])
    text = capsys.readouterr().out
    docs = (Path(__file__).resolve().parents[2] / "docs" / "ros.md").read_text()
    for status in ExitStatus:
        assert f"\n  {int(status)} " in text or f" {int(status)}: " in text, status
        assert f"| {int(status)} |" in docs, status


def test_a_camera_whose_topics_are_missing_exits_3_naming_it(sample_bag, tmp_path, capsys):
    bad = rewrite_bag(sample_bag, tmp_path / "bad",
                      keypoints_only(lambda t, s, m: [] if t == "/cam2/keypoints" else keep(t, s, m)))
    status, out, _ = refiner(bad, tmp_path / "out", capsys)
    assert status == ExitStatus.SALVAGED
    assert "lost: camera cam2: topic /cam2/keypoints not in the bag; camera cam2 left out" in out
    assert "warning: camera cam2" not in out  # said once
    diag, _ = last_diagnostics(tmp_path / "out")
    assert "camera cam2 left out" in diag.message
