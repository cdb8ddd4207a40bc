"""The `refiner` command: transport selection, its messages, and Ctrl-C or kill in the middle of a bag run."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest

from avatarpose_core.rosmsg import BagReader
from avatarpose_ros.cli import main
from avatarpose_ros.exits import ExitStatus


def _ignore_signals() -> None:
    """As a background shell starts its children: SIGINT (and here SIGTERM too) ignored, kept across exec."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)


def test_without_rclpy_and_without_a_transport_it_says_how_to_run(capsys):
    assert main([]) == 2
    err = capsys.readouterr().err
    assert "rclpy is not available" in err and "--dds" in err and "--bag IN --out OUT" in err


def test_help_documents_the_transports_and_tools(capsys):
    try:
        main(["--help"])
    except SystemExit as exc:
        assert exc.code == 0
    out = capsys.readouterr().out
    for word in ("--bag", "--out", "--stage", "--preset", "--copy-inputs", "--dds", "--domain", "play", "listen",
                 "/avatarpose/people", "Foxglove", "RViz"):
        assert word in out, word


def test_out_without_bag_and_a_bad_refine_preset_are_clear_errors(capsys, sample_bag, tmp_path):
    assert main(["--out", str(tmp_path / "o")]) == 1
    assert "--out is for bag runs" in capsys.readouterr().err
    assert main(["--bag", str(sample_bag), "--out", str(tmp_path / "o"), "--stage", "full",
                 "--refine-preset", "best"]) == 1
    assert "unknown refine preset" in capsys.readouterr().err and not (tmp_path / "o").exists()


def test_dds_without_cameras_says_what_to_give(capsys):
    assert main(["--dds", "--domain", "3"]) == 1
    assert "--cameras cam0,cam1" in capsys.readouterr().err


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["ctrl-c", "kill"])
def test_ctrl_c_mid_run_leaves_a_valid_bag_with_the_finished_frames(sample_bag, tmp_path, signum):
    """Started with both signals ignored, as from a background shell: the refiner handles them itself."""
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "avatarpose_ros.cli", "--bag", str(sample_bag), "--out", str(out),
                             "--window", "2", "--stride", "2"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            env=dict(os.environ, PYTHONUNBUFFERED="1"), preexec_fn=_ignore_signals)
    os.set_blocking(proc.stderr.fileno(), False)
    seen, deadline = b"", time.monotonic() + 120
    while b" 2/16" not in seen and time.monotonic() < deadline and proc.poll() is None:
        seen += proc.stderr.read() or b""
        time.sleep(0.05)
    assert b" 2/16" in seen, seen.decode(errors="replace")
    proc.send_signal(signum)  # during the second window's SMPL fit
    stdout, _ = proc.communicate(timeout=60)
    assert proc.returncode == 128 + signum, stdout  # 130 for SIGINT, 143 for SIGTERM
    assert b"refiner interrupted" in stdout and f"exit status: {128 + signum}".encode() in stdout
    with BagReader(out) as bag:
        assert bag.damage is None
        count = bag.topics["/avatarpose/people"].count
        assert count % 2 == 0 and 2 <= count < 16  # whole windows only
        assert len(list(bag.messages(["/avatarpose/markers"]))) == count


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["ctrl-c", "kill"])
def test_the_live_dds_refiner_ends_cleanly_on_ctrl_c_and_kill(loopback_env, signum):
    """A live node's normal end is a signal (ros2 launch sends SIGINT): exit 0 after a clean shutdown, even
    when started with both signals ignored."""
    from ros_dds_ids import domain_id

    proc = subprocess.Popen([sys.executable, "-m", "avatarpose_ros.cli", "--dds", "--loopback", "--domain",
                             str(domain_id(7 + (signum == signal.SIGTERM))), "--cameras", "cam0,cam1", "--preset", "joints"],
                            stderr=subprocess.PIPE, env=loopback_env, preexec_fn=_ignore_signals)
    os.set_blocking(proc.stderr.fileno(), False)
    seen, deadline = b"", time.monotonic() + 60
    while b"refiner on DDS domain" not in seen and time.monotonic() < deadline and proc.poll() is None:
        seen += proc.stderr.read() or b""
        time.sleep(0.05)
    assert b"refiner on DDS domain" in seen, seen.decode(errors="replace")
    proc.send_signal(signum)
    try:
        _, err = proc.communicate(timeout=30)
    finally:
        proc.kill()
    assert proc.returncode == 0, (seen + err).decode(errors="replace")
    assert b"interrupted" in seen + err and b"lost:" not in seen + err


def test_a_live_dds_run_whose_input_lost_messages_exits_3(sample_bag, loopback_env, tmp_path):
    """Live input lost is named at the end (`lost:`) and the exit status says so: cam1's images, in an
    encoding the refiner cannot use, are dropped (their keypoints are used)."""
    from ros_bagtools import rewrite_bag
    from ros_dds_ids import domain_id

    def yuv(topic, stamp, msg):
        if topic == "/cam1/image_raw":
            msg.encoding = "yuv422"
        yield topic, stamp, msg

    bag = rewrite_bag(sample_bag, tmp_path / "yuv", yuv)
    common = ["--domain", str(domain_id(9)), "--loopback"]
    proc = subprocess.Popen([sys.executable, "-m", "avatarpose_ros.cli", "--dds", *common, "--cameras",
                             "cam0,cam1,cam2,cam3", "--preset", "joints", "--sensor-qos", "reliable", "--idle-exit", "2",
                             "--duration", "100"], stderr=subprocess.PIPE, env=loopback_env)
    try:
        play = subprocess.run([sys.executable, "-m", "avatarpose_ros.tools.play_bag", str(bag), *common, "--wait-for", "1",
                               "--wait", "30", "--reliable"], env=loopback_env, capture_output=True, text=True, timeout=100)
        assert play.returncode == 0, play.stderr
        _, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == ExitStatus.SALVAGED, err.decode(errors="replace")
    assert b"lost: topic /cam1/image_raw: unsupported image encoding 'yuv422'" in err
