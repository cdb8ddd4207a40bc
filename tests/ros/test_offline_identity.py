"""`refiner --offline` on a bag: a person unseen for longer than the live re-finding window (60 frames)
keeps one id over the whole bag, because identities are stitched over all of it; without --offline the
same bag gives that person a second id (what a live run can know)."""
from __future__ import annotations

import numpy as np
import pytest

from avatarpose_core.cameras.rig import camera_ring
from avatarpose_core.capture import MultiViewFrame, PersonKeypoints2D, ViewFrame
from avatarpose_core.init.completion import standing_template
from avatarpose_core.rosmsg.capture_bag import write_capture_bag
from avatarpose_ros.config import RefinerConfig
from avatarpose_ros.transports.bag import run_bag

FRAMES, GONE = 100, range(10, 80)     # person B is seen by no camera for 70 frames


def standing(x: float, yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return standing_template("body25") @ np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]).T + np.array([x, 0.0, 0.0])


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    cameras = camera_ring(4, radius=4.0, width=320, height_px=240)
    people = [standing(-0.7, 0.0), standing(0.7, np.pi)]

    def frame(f: int) -> MultiViewFrame:
        seen = people[:1] if f in GONE else people
        views = {n: ViewFrame(camera=c, keypoints=[PersonKeypoints2D.from_array(
            np.hstack([c.project(X), np.full((25, 1), 0.9)]), "body25") for X in seen]) for n, c in cameras.items()}
        return MultiViewFrame(index=f, stamp_ns=1_000_000_000 + f * 33_333_333, views=views)

    path = tmp_path_factory.mktemp("bag") / "gone"
    write_capture_bag(path, cameras, (frame(f) for f in range(FRAMES)), skeleton="body25", images=False, masks=False)
    return path


def ids_of_b(run) -> set[int]:
    assert len(run.results) == FRAMES and not run.error
    assert [len(p.people) for p in run.results] == [1 if f in GONE else 2 for f in range(FRAMES)]
    return {p.track_id for pf in run.results for p in pf.people if np.mean(p.joints[:, 0]) > 0}


@pytest.mark.parametrize("offline, ids", [(True, 1), (False, 2)])
def test_a_person_gone_for_70_frames_keeps_one_id_with_offline(bag, tmp_path, offline, ids):
    config = RefinerConfig(use_images=False, use_masks=False, preset="joints", offline=offline, sensor_qos="reliable")
    run = run_bag(bag, tmp_path / "out", config, progress=False)
    assert len(ids_of_b(run)) == ids
