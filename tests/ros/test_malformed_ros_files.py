"""The refiner's own file readers (the parameters YAML, an OpenCV calibration folder), given malformed files,
raise RefinerError naming the file; on the command line that is exit status 1 and nothing is written."""
from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from avatarpose_core.cameras import read_4da_calibration, write_opencv_calibration
from avatarpose_ros.cli import main
from avatarpose_ros.config import RefinerConfig
from avatarpose_ros.errors import RefinerError
from avatarpose_ros.exits import ExitStatus
from avatarpose_ros.inputs import Calibration

REPO = Path(__file__).resolve().parents[2]
FOUR_DA = '{"0": {"K": [1000, 0, 320, 0, 1000, 240, 0, 0, 1], "RT": [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 2], ' \
          '"imgSize": [640, 480]}}'


def _parameters(folder: Path) -> Path:
    return Path(shutil.copy(REPO / "config" / "refiner.yaml", folder / "refiner.yaml"))


def _calibration(folder: Path) -> Path:
    (folder / "c.json").write_text(FOUR_DA)
    write_opencv_calibration(read_4da_calibration(folder / "c.json"), folder / "intri.yml", folder / "extri.yml")
    return folder / "intri.yml"


def _garbage(path: Path) -> None:
    path.write_bytes(np.random.default_rng(3).integers(0, 256, 2000, np.uint8).tobytes())


# (what, write a valid file -> path, read it, corruption -> overwrite). A YAML file cut short is often still
# valid YAML (a mapping of fewer keys: the format has no end marker), so truncation is not among the
# parameters file's cases; the calibration reader names what is missing.
READERS = {
    "parameters": (_parameters, RefinerConfig.from_yaml),
    "calibration folder": (_calibration, lambda p: Calibration.from_folder(p.parent)),
}
CORRUPTIONS = {
    "parameters": {
        "empty": lambda p: p.write_bytes(b""),
        "wrong type": lambda p: p.write_text("- window\n- 16\n"),
        "wrong value type": lambda p: p.write_text("window: [16]\n"),
        "garbage bytes": _garbage,
        "NaN values": lambda p: p.write_text("slop: .nan\n"),
        "broken YAML": lambda p: p.write_text("window: [16\n"),
    },
    "calibration folder": {
        "empty": lambda p: p.write_bytes(b""),
        "truncated": lambda p: p.write_bytes(p.read_bytes()[: len(p.read_bytes()) // 2]),
        "wrong type": lambda p: p.write_text('%YAML:1.0\n---\nnames: "0"\n'),
        "garbage bytes": _garbage,
        "NaN values": lambda p: p.write_text(p.read_text().replace("[ 1000., 0., 320.", "[ .nan, 0., 320.")),
    },
}
CASES = [pytest.param(what, corruption, id=f"{what}: {corruption}") for what in READERS for corruption in CORRUPTIONS[what]]


@pytest.mark.parametrize("what", READERS)
def test_the_valid_files_read(tmp_path, what):
    write, read = READERS[what]
    assert read(write(tmp_path)) is not None


@pytest.mark.parametrize("what,corruption", CASES)
def test_a_malformed_file_gives_a_refiner_error_naming_it(tmp_path, what, corruption):
    write, read = READERS[what]
    path = write(tmp_path)
    CORRUPTIONS[what][corruption](path)
    with pytest.raises(RefinerError) as caught:
        read(path)
    assert path.name in str(caught.value), caught.value


@pytest.mark.parametrize("what", READERS)
def test_on_the_command_line_it_is_exit_status_1_and_nothing_is_written(tmp_path, sample_bag, capsys, what):
    write, _ = READERS[what]
    path = write(tmp_path)
    _garbage(path)
    option = ["--config", str(path)] if what == "parameters" else ["--calibration", str(path.parent)]
    status = main(["--bag", str(sample_bag), "--out", str(tmp_path / "out"), "--no-progress", *option])
    assert status == ExitStatus.ERROR and path.name in capsys.readouterr().err
    assert not (tmp_path / "out").exists()
