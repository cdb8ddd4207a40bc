"""The Shelf pipeline on its first 40 frames: real detections -> tracked people scored with the protocol."""

import numpy as np
import pytest

from avatarpose_core.bench.shelf import FIRST_FRAME, run_pipeline, shelf_predictions, write_npz
from avatarpose_core.cameras import read_4da_calibration
from avatarpose_core.init.association import ViewGeometry
from avatarpose_core.init.openpose import read_detections
from avatarpose_core.metrics import group_by_frame, shelf_pcp
from avatarpose_core.shared_data import SHARED_DATA

DATA = SHARED_DATA / "shelf_4da"
FRAMES = 40


@pytest.mark.skipif(not DATA.exists(), reason="shared Shelf data (../shared/data/shelf_4da) not present")
def test_first_frames_of_shelf(tmp_path):
    cams = read_4da_calibration(DATA / "shelf" / "calibration.json")
    names = sorted(cams, key=int)
    dets = [read_detections(DATA / "shelf" / "detection" / f"{n}.txt", cams[n].width, cams[n].height)[:FRAMES]
            for n in names]
    seq, wall_s, cpu_s = run_pipeline(dets, ViewGeometry.from_cameras([cams[n] for n in names]))
    joints, frame, track = shelf_predictions(seq, "ears")
    assert joints.shape[1:] == (14, 3) and frame.min() >= FIRST_FRAME and frame.max() < FIRST_FRAME + FRAMES
    gt = np.load(DATA / "shelf_gt_frames300_600_mm.npz")
    result = shelf_pcp(group_by_frame(joints, frame, gt["frames"][:FRAMES]), gt["gt"][:, :FRAMES])
    assert result.recall == 1.0
    assert result.per_actor[0] > 97.0 and result.average > 95.0      # actors 1 and 3 are in these frames
    assert len(np.unique(track[frame == FIRST_FRAME])) == len(track[frame == FIRST_FRAME])
    out = tmp_path / "sub" / "pred.npz"
    write_npz(out, joints=joints, frame=frame, track=track)
    back = np.load(out)
    assert sorted(back.files) == ["frame", "joints", "track"] and list(tmp_path.glob("sub/*.tmp*")) == []
