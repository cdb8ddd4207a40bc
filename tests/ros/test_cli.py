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
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "avatarpose_ros.cli", "--bag", str(sample_bag), "--out", str(out),
                             "--window", "2", "--stride", "2"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            env=dict(os.environ, PYTHONUNBUFFERED="1"))
    os.set_blocking(proc.stderr.fileno(), False)
    seen, deadline = b"", time.monotonic() + 120
    while b" 2/16" not in seen and time.monotonic() < deadline and proc.poll() is None:
        seen += proc.stderr.read() or b""
        time.sleep(0.05)
    assert b" 2/16" in seen, seen.decode(errors="replace")
    proc.send_signal(signum)  # during the second window's SMPL fit
    stdout, _ = proc.communicate(timeout=60)
    assert proc.returncode == 130, stdout
    assert b"refiner interrupted" in stdout
    with BagReader(out) as bag:
        assert bag.damage is None
        count = bag.topics["/avatarpose/people"].count
        assert count % 2 == 0 and 2 <= count < 16  # whole windows only
        assert len(list(bag.messages(["/avatarpose/markers"]))) == count
