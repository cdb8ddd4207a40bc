"""`python -m avatarpose_core.synth`, run in-process and as a process (killed mid-render)."""
import json
import os
import signal
import subprocess
import sys
import time

import pytest

from avatarpose_core.synth.__main__ import build_parser, main


def test_help_documents_every_option_and_its_default(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    text = capsys.readouterr().out
    for option in ("--motion", "--people", "--cameras", "--frames", "--fps", "--start", "--size",
                   "--detector-noise", "--mask-errors", "--distortion", "--clothing", "--subdivide", "--seed",
                   "--out", "--bag"):
        assert option in text
    assert "default: 30.0" in text and "default: real" in text
    args = build_parser().parse_args(["--size", "320x240"])
    assert args.size == (320, 240) and args.fps == 30.0 and args.detector_noise == "real"
    assert args.clothing == 0.0 and not args.subdivide
    assert build_parser().parse_args(["--clothing", "0.03"]).clothing == 0.03


def test_cli_writes_folder_and_bag(tmp_path, capsys):
    rc = main(["--motion", "arm_over_shoulder", "--cameras", "2", "--frames", "2", "--size", "64x48", "--seed", "1",
               "--clothing", "0.03", "--out", str(tmp_path / "folder"), "--bag", str(tmp_path / "bag")])
    assert rc == 0
    assert json.loads((tmp_path / "folder" / "scene.json").read_text())["config"]["clothing"] == 0.03
    assert (tmp_path / "folder" / "images" / "cam1" / "000001.png").is_file()
    assert (tmp_path / "bag" / "metadata.yaml").is_file()
    out = capsys.readouterr().out
    assert "2 people, 2 cameras, 2 frames at 64x48" in out and "total" in out


def test_cli_errors_name_the_problem(tmp_path, capsys):
    assert main(["--motion", "hug", "--frames", "2"]) == 2
    assert "--out" in capsys.readouterr().err
    (tmp_path / "taken").mkdir()
    assert main(["--out", str(tmp_path / "taken")]) == 2
    assert "exists already" in capsys.readouterr().err
    assert main(["--motion", str(tmp_path / "a.bvh"), str(tmp_path / "b.bvh"), "--out", str(tmp_path / "x")]) == 1
    assert "a.bvh not found" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()
    with pytest.raises(SystemExit):
        main(["--size", "big", "--out", str(tmp_path / "y")])


def test_killed_mid_render_leaves_nothing_behind(tmp_path):
    proc = subprocess.Popen([sys.executable, "-m", "avatarpose_core.synth", "--motion", "hug", "--frames", "48",
                             "--bag", str(tmp_path / "bag"), "--out", str(tmp_path / "folder")],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=dict(os.environ, PYTHONUNBUFFERED="1"))
    os.set_blocking(proc.stderr.fileno(), False)
    seen, deadline = b"", time.monotonic() + 120
    while b"synth frames" not in seen and time.monotonic() < deadline and proc.poll() is None:
        seen += proc.stderr.read() or b""
        time.sleep(0.02)
    assert b"synth frames" in seen, seen.decode(errors="replace")
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130 and b"interrupted; nothing written" in err
    assert list(tmp_path.iterdir()) == []          # no target, no hidden partial folder
