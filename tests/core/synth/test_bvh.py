"""The BVH parser and forward kinematics, on the real CMU interaction takes and on malformed input."""

import numpy as np
import pytest

from avatarpose_core.shared_data import SHARED_DATA
from avatarpose_core.synth.bvh import BVHError, forward_kinematics, parse_bvh, read_bvh, rest_positions

DATA = SHARED_DATA / "cmu_interaction"
needs_data = pytest.mark.skipif(not DATA.is_dir(), reason=f"CMU interaction data not found at {DATA}")
CMU_UNIT_M = 0.0254 / 0.45

SIMPLE = """HIERARCHY
ROOT hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
  JOINT knee
  {
    OFFSET 0 -2 0
    CHANNELS 3 Xrotation Yrotation Zrotation
    End Site
    {
      OFFSET 0 -3 0
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.5
0 10 0 0 0 0 0 0 0
1 10 0 90 0 0 90 0 0
"""


@needs_data
@pytest.mark.parametrize("name,frames", [("18_01", 304), ("19_01", 304), ("20_11", 233), ("21_11", 233),
                                         ("22_01", 783), ("23_01", 783)])
def test_real_takes_parse_with_the_documented_layout(name, frames):
    motion = read_bvh(DATA / f"{name}.bvh")
    sk = motion.skeleton
    assert sk.num_joints == 31 and sk.num_channels == 96
    assert motion.num_frames == frames  # frame 0 (T-pose) included; the retargeter drops it
    assert motion.drop_first_frames(1).num_frames == frames - 1
    assert motion.fps == pytest.approx(120.0, abs=1e-2)
    assert sk.channels[0] == ("Xposition", "Yposition", "Zposition", "Zrotation", "Yrotation", "Xrotation")
    assert sk.parents[sk.index("LeftFoot")] == sk.index("LeftLeg")
    assert sk.end_sites[sk.index("Head")] is not None


@needs_data
def test_units_and_bone_lengths_are_constant_over_time():
    motion = read_bvh(DATA / "18_01.bvh").drop_first_frames(1)
    _, positions = forward_kinematics(motion)
    positions = positions * CMU_UNIT_M
    sk = motion.skeleton
    child = np.arange(1, sk.num_joints)
    lengths = np.linalg.norm(positions[:, child] - positions[:, sk.parents[child]], axis=-1)
    assert np.ptp(lengths, axis=0).max() < 1e-9
    assert np.allclose(lengths[0], np.linalg.norm(sk.offsets[child], axis=-1) * CMU_UNIT_M)
    # an adult: head joint 1.3-1.6 m above the floor, feet near y=0, hips about 1 m
    head = positions[:, sk.index("Head"), 1]
    assert 1.3 < np.median(head) < 1.6
    assert abs(np.percentile(positions[:, sk.index("LeftToeBase"), 1], 5)) < 0.1
    assert 0.85 < np.median(positions[:, 0, 1]) < 1.1
    # the shin (LeftLeg -> LeftFoot) of an adult is 35-50 cm
    shin = np.linalg.norm(sk.offsets[sk.index("LeftFoot")]) * CMU_UNIT_M
    assert 0.35 < shin < 0.5


def test_channel_order_and_end_site_are_honoured():
    motion = parse_bvh(SIMPLE.replace("\n", "\r\n"), "simple.bvh")
    rot, pos = forward_kinematics(motion)
    assert np.allclose(pos[0], [[0, 10, 0], [0, 8, 0]])
    # frame 1: root translated by x=1 and turned 90 deg about Z; the knee then X-rotated (no effect on
    # its own position, only on what hangs below it)
    assert np.allclose(pos[1, 0], [1, 10, 0])
    assert np.allclose(pos[1, 1], [1 + 2, 10, 0], atol=1e-12)  # Rz(90) maps (0,-2,0) to (2,0,0)
    expected = np.array([[0, -1, 0], [1, 0, 0], [0, 0, 1]]) @ np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]])
    assert np.allclose(rot[1, 1], expected, atol=1e-12)
    assert np.allclose(rest_positions(motion.skeleton), [[0, 0, 0], [0, -2, 0]])


@pytest.mark.parametrize("broken,line,message", [
    (SIMPLE.replace("0 -2 0", "0 -2"), 8, "OFFSET needs 3"),
    (SIMPLE.replace("CHANNELS 3 X", "CHANNELS 4 X"), 9, "says 4 channels"),
    (SIMPLE.replace("Frames: 2", "Frames: 3"), 20, "header says 3 frames, file has 2"),
    (SIMPLE.replace("1 10 0 90 0 0 90 0 0", "1 10 0 90 0 0 90 0"), 20, "frame 1 has 8 values"),
    (SIMPLE.replace("0 10 0 0 0 0 0 0 0", "0 10 0 0 zero 0 0 0 0"), 19, "not a number"),
    (SIMPLE.replace("Yrotation Xrotation\n  JOINT", "Wrotation Xrotation\n  JOINT"), 5, "bad channel list"),
    (SIMPLE[:SIMPLE.index("MOTION")], 15, "unexpected end of file"),
    (SIMPLE[:150], 9, "unexpected 'C'"),
], ids=["offset", "channel-count", "frame-count", "values-per-frame", "not-a-number", "channel-name",
        "no-motion", "truncated"])
def test_malformed_files_name_file_and_line(broken, line, message):
    with pytest.raises(BVHError, match=rf"^bad\.bvh:{line}: .*{message}"):
        parse_bvh(broken, "bad.bvh")


def test_missing_file_is_named(tmp_path):
    with pytest.raises(BVHError, match="nothere.bvh"):
        read_bvh(tmp_path / "nothere.bvh")
