"""4DA BODY_25 detection files: parsing, malformed input, PAF assembly."""
from pathlib import Path

import numpy as np
import pytest

from avatarpose_core.init.errors import InitError
from avatarpose_core.init.openpose import PAF_EXPONENT, PAF_LIMBS, DetectionFrame, assemble_people, read_detections
from avatarpose_core.shared_data import SHARED_DATA

SHELF = SHARED_DATA / "shelf_4da" / "shelf"


def write_frame_file(path: Path, frames: list[DetectionFrame], width: int, height: int) -> None:
    """Write frames in the 4DA text layout (coordinates normalised by W-1, H-1; raw PAF = paf^(1/0.2))."""
    lines = [f"4 {len(frames)}"]
    for fr in frames:
        for c in fr.candidates:
            lines.append(str(len(c)))
            for row, scale in zip(c.T, (width - 1, height - 1, 1)):
                lines.append(" ".join(f"{v / scale:.9g}" for v in row))
        for paf in fr.pafs:
            for row in paf:
                lines.append(" ".join(f"{v ** (1 / PAF_EXPONENT):.9g}" for v in row))
            if paf.size == 0:
                lines.append("")
    path.write_text("\n".join(lines) + "\n")


def two_people_frame() -> DetectionFrame:
    """Two people: person A's joints at x = 100 + j, person B's at x = 500 + j; strong PAFs within a
    person, weak across, except one strong wrong link that greedy one-to-one matching must lose."""
    cands = []
    for j in range(25):
        if j in (19, 20, 21, 22, 23, 24):        # no feet
            cands.append(np.zeros((0, 3)))
        else:
            cands.append(np.array([[100.0 + j, 50.0 + 10 * j, 0.9], [500.0 + j, 50.0 + 10 * j, 0.8]]))
    pafs = []
    for a, b in PAF_LIMBS:
        na, nb = len(cands[a]), len(cands[b])
        if na and nb:
            m = np.full((na, nb), 0.1)
            np.fill_diagonal(m, 0.9)
            pafs.append(m)
        else:
            pafs.append(np.zeros((na, nb)))
    pafs[3][0, 1] = 0.8                          # limb 8-9: A's mid-hip to B's R-hip, weaker than 0.9
    return DetectionFrame(cands, pafs)


def test_round_trip_and_assembly(tmp_path):
    frame = two_people_frame()
    path = tmp_path / "0.txt"
    write_frame_file(path, [frame, frame], 1001, 801)
    frames = read_detections(path, 1001, 801)
    assert len(frames) == 2
    np.testing.assert_allclose(frames[1].candidates[4], frame.candidates[4], atol=1e-4)
    np.testing.assert_allclose(frames[0].pafs[3], frame.pafs[3], atol=1e-6)
    people = assemble_people(frames[0])
    assert len(people) == 2
    a, b = people                                # strongest (A, score .9) first
    assert a.skeleton == "body25" and a.points.shape == (25, 2)
    np.testing.assert_allclose(a.points[:19, 0], 100 + np.arange(19), atol=1e-3)
    np.testing.assert_allclose(b.points[:19, 0], 500 + np.arange(19), atol=1e-3)
    assert not a.valid[19:].any() and np.isnan(a.points[19:]).all()


def test_weak_links_do_not_join_people():
    frame = two_people_frame()
    for paf in frame.pafs:
        if paf.shape == (2, 2):
            paf[:] = [[0.9, 0.1], [0.1, 0.9]]
    frame.pafs[0][:] = 0.1                      # neck-midhip too weak: torso halves stay apart
    frame.pafs[1][:] = [[0.9, 0.1], [0.1, 0.9]]
    people = assemble_people(frame)
    # each body splits into an upper part (neck...) and a legs part (mid-hip, hips, legs): 4 people
    assert len(people) == 4
    assert all(np.isnan(p.points[1]).all() != np.isnan(p.points[8]).all() for p in people)


@pytest.mark.parametrize("text, message", [
    ("3 1\n", "not BODY_25"),
    ("4 1\n1\n0.5\n0.5\n", "file ends"),
    ("4 1\n1\n0.5\nabc\n0.9\n", ":4: frame 0 joint 0 candidates: 'abc' is not a number"),
    ("4 1\n-1\n", ":2: frame 0 joint 0 candidate count must be a non-negative integer"),
])
def test_malformed_files_name_file_and_line(tmp_path, text, message):
    path = tmp_path / "bad.txt"
    path.write_text(text)
    with pytest.raises(InitError, match=message) as info:
        read_detections(path, 100, 100)
    assert str(path) in str(info.value)


def test_trailing_values_and_missing_file(tmp_path):
    frame = two_people_frame()
    path = tmp_path / "0.txt"
    write_frame_file(path, [frame], 101, 101)
    path.write_text(path.read_text() + "7\n")
    with pytest.raises(InitError, match="values after the 1 frames"):
        read_detections(path, 101, 101)
    with pytest.raises(InitError, match="cannot read"):
        read_detections(tmp_path / "absent.txt", 101, 101)


@pytest.mark.skipif(not SHELF.exists(), reason="shared Shelf data (../shared/data/shelf_4da) not present")
def test_shelf_file_parses_and_groups():
    frames = read_detections(SHELF / "detection" / "0.txt", 1032, 776)
    assert len(frames) == 301
    counts = [len(assemble_people(f)) for f in frames[:50]]
    assert 2 <= min(counts) and max(counts) <= 6
    for c in frames[0].candidates:
        assert (c[:, 0] >= 0).all() and (c[:, 0] <= 1031).all() and (c[:, 2] <= 1).all()
