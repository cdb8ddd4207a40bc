"""Initialiser.set_cameras: a camera calibrated late joins, a changed calibration replaces the old one,
and the tracks (in 3D) go on with their ids."""
import numpy as np
import pytest

from avatarpose_core.init.errors import InitError
from avatarpose_core.init.initialiser import InitConfig, Initialiser

from .rig import ring
from .test_init_initialiser import make_frame, walkers


def test_a_camera_added_and_one_changed_keep_the_tracks():
    cams = ring(4)
    init = Initialiser({c.name: c for c in cams[:3]}, InitConfig(fit_smpl=False))
    first = init.process_window([make_frame(cams[:3], f, walkers(f)) for f in range(4)])
    moved = cams[1].replace(t=cams[1].t + np.array([0.05, 0.0, 0.0]))   # cam1 recalibrated
    later = [cams[0], moved, cams[2], cams[3]]                          # and cam3 calibrated late
    init.set_cameras({"cam1": moved, "cam3": cams[3]})
    assert init.names == ["cam0", "cam1", "cam2", "cam3"] and init.geometry.names == init.names
    second = init.process_window([make_frame(later, f, walkers(f)) for f in range(4, 8)])
    assert [len(p) for p in first + second] == [2] * 8
    assert {tuple(sorted(p.track_ids)) for p in first + second} == {(0, 1)}
    for pf in second:
        for person in pf.people:
            err = min(np.linalg.norm(person.joints - X, axis=1).mean() for X in walkers(pf.index))
            assert err < 0.02, err
    with pytest.raises(InitError, match="camera 'cam1'.*differs"):   # the old cam1 is no longer the one in use
        init.process_window([make_frame(cams, 8, walkers(8))])


def test_set_cameras_checks_names():
    cams = ring(2)
    init = Initialiser({cams[0].name: cams[0]}, InitConfig(fit_smpl=False))
    with pytest.raises(InitError, match="must be a Camera named 'camX'"):
        init.set_cameras({"camX": cams[1]})
