"""The Shelf benchmark end to end on all 301 frames: real detections -> tracked people scored with the
protocol. Its average PCP is the README's headline figure, pinned here within 0.05; the identity figures
(track count, ID switches, IDF1) and the tuning / held-out ranges are checked beside it."""
import re
from pathlib import Path

import numpy as np
import pytest

from avatarpose_core.bench import shelf
from avatarpose_core.bench.shelf import FIRST_FRAME, write_npz
from avatarpose_core.shared_data import SHARED_DATA

DATA = SHARED_DATA / "shelf_4da"
README = Path(__file__).resolve().parents[3] / "README.md"


def readme_shelf_average() -> float:
    """The average PCP of the README figures table's Shelf row (the bold figure)."""
    row = next(line for line in README.read_text(encoding="utf-8").splitlines() if line.startswith("| Shelf, 301"))
    return float(re.search(r"average \*\*([0-9.]+)\*\*", row).group(1))


@pytest.mark.skipif(not DATA.exists(), reason="shared Shelf data (../shared/data/shelf_4da) not present")
def test_full_shelf_pcp_is_the_readme_figure(tmp_path, capsys):
    out = tmp_path / "sub" / "pred.npz"
    result = shelf.main(["--out", str(out)])
    assert result["frames"] == 301 and result["scorer_check"]["ok"]
    assert result["ours"]["pcp_average"] == pytest.approx(readme_shelf_average(), abs=0.05)
    assert result["ours"]["pcp_average"] == pytest.approx(97.92, abs=0.05)   # and the README says 97.92
    assert result["ours"]["recall@500"] == 1.0
    # identity: every annotated actor keeps one id, and clutter does not become people (4 actors are
    # annotated and one more person crosses the back of the room, as in 4D Association's output)
    assert result["tracks"] <= 5
    assert sorted(result["ranges"]) == ["300:450", "300:600", "451:600"]
    whole = result["ranges"]["300:600"]
    assert whole["ours"]["tracks"] == result["tracks"] and whole["peer_4da"]["tracks"] == 5
    assert whole["ours"]["id_switches"] == 0 and whole["ours"]["idr"] == 100.0
    assert whole["ours"]["idf1"] > 70.0 and whole["peer_4da"]["idf1"] == pytest.approx(74.62, abs=0.01)
    assert whole["ours"]["pcp_average"] == result["ours"]["pcp_average"]
    assert result["ranges"]["300:450"]["ours"]["pcp_average"] == pytest.approx(98.29, abs=0.05)
    assert result["fps"] > 0 and result["fps_spread"]["n"] == 1
    assert result["peer_speed"]["label"] == "measured once on this machine type, not in this run"
    back = np.load(out)
    assert sorted(back.files) == ["frame", "joints", "track"] and list(tmp_path.glob("sub/*.tmp*")) == []
    assert back["joints"].shape[1:] == (14, 3)
    assert back["frame"].min() >= FIRST_FRAME and back["frame"].max() < FIRST_FRAME + 301
    for f in np.unique(back["frame"]):           # one prediction per track and frame
        tracks = back["track"][back["frame"] == f]
        assert len(np.unique(tracks)) == len(tracks)


def test_whole_process_figures_are_spreads_against_the_labelled_peer(monkeypatch, caplog):
    runs = {"wall_s": [4.0, 5.0, 6.0], "cpu_s": [3.5, 4.5, 5.5],
            "results": [{"frames": 301, "fps": fps, "parse_s": 0.4, "score_s": 0.1,
                         "ours": {"pcp_average": 97.92}, "peer_4da": {"pcp_average": 97.92}} for fps in (90, 100, 110)]}
    monkeypatch.setattr(shelf, "whole_processes", lambda n, argv: runs)
    with caplog.at_level("INFO"):
        result = shelf.main(["--processes", "3", "--data", str(Path(__file__).parent)])
    assert result["whole_process_wall_s"] == {"min": 4.0, "median": 5.0, "max": 6.0, "n": 3}
    assert result["per_frame_fps"]["median"] == 100
    ratio = result["peer_whole_process_ratio"]
    assert ratio["median"] == round(shelf.PEER_WHOLE_PROCESS_S / 5.0, 2) and ratio["min"] < ratio["max"]
    assert result["peer_label"] == "measured once on this machine type, not in this run"
    assert "not in this run" in caplog.text


def test_write_npz_leaves_no_temporary_file(tmp_path):
    out = tmp_path / "sub" / "pred.npz"
    write_npz(out, joints=np.zeros((2, 14, 3)), frame=np.array([300, 301]), track=np.array([0, 1]))
    back = np.load(out)
    assert sorted(back.files) == ["frame", "joints", "track"] and list(tmp_path.glob("sub/*.tmp*")) == []


@pytest.mark.skipif(not DATA.exists(), reason="shared Shelf data (../shared/data/shelf_4da) not present")
def test_frames_option_runs_and_scores_only_that_range():
    result = shelf.main(["--frames", "440:460"])
    assert result["frames"] == 21 and result["frame_range"] == [440, 460]
    assert sorted(result["ranges"]) == ["440:450", "440:460", "451:460"]
    assert result["ranges"]["440:460"]["ours"]["frames"] == [440, 460]
    with pytest.raises(SystemExit):
        shelf.main(["--frames", "290:310"])
    with pytest.raises(SystemExit):
        shelf.main(["--frames", "400:300"])
