"""PersonPose / PeopleFrame: shapes, dtypes, NaN joints as missing, unique track ids."""
import numpy as np
import pytest

from avatarpose_core.people import PeopleError, PeopleFrame, PersonPose


def pose(track_id=0, **changes):
    fields = dict(betas=np.zeros(10), global_orient=[0.1, 0.0, 0.0], body_pose=np.zeros(69),
                  transl=[0.0, 0.0, 1.0], joints=np.zeros((24, 3)))
    return PersonPose(track_id=track_id, **{**fields, **changes})


def test_person_pose_holds_float64_and_allows_missing_joints():
    joints = np.zeros((14, 3), dtype=np.float32)
    joints[2] = np.nan
    p = pose(joints=joints, joint_set="shelf14", confidence=0.5, body_model="smpl")
    assert p.joints.dtype == np.float64 and p.betas.dtype == np.float64 and np.isnan(p.joints[2]).all()
    assert p.pose.shape == (72,) and p.pose[0] == pytest.approx(0.1)


@pytest.mark.parametrize("change, message", [
    (dict(betas=np.zeros(11)), r"person 0: betas must have shape \(10,\)"),
    (dict(body_pose=np.zeros(72)), r"person 0: body_pose must have shape \(69,\)"),
    (dict(transl=[0.0, np.nan, 0.0]), "person 0: transl has non-finite values"),
    (dict(joints=np.zeros((24, 2))), r"person 0: joints must have shape \(J, 3\)"),
    (dict(joints=np.full((24, 3), np.inf)), "person 0: joints contain inf"),
    (dict(confidence=1.5), r"person 0: confidence must be in \[0, 1\]"),
    (dict(joint_set=""), "person 0: joint_set must be a non-empty"),
])
def test_invalid_person(change, message):
    with pytest.raises(PeopleError, match=message):
        pose(**change)


def test_people_frame():
    frame = PeopleFrame(7, 123, [pose(0), pose(3), pose(-1), pose(-1)])
    assert len(frame) == 4 and frame.track_ids == [0, 3, -1, -1]
    assert frame.get(3).track_id == 3 and frame.get(5) is None
    assert frame.joints_array().shape == (4, 24, 3)
    assert PeopleFrame(0, 0).joints_array().shape == (0, 0, 3)
    with pytest.raises(PeopleError, match="people frame 7: track id 3 appears twice"):
        PeopleFrame(7, 0, [pose(3), pose(3)])
    with pytest.raises(PeopleError, match="people frame 7: people have different joint sets"):
        PeopleFrame(7, 0, [pose(0), pose(1, joints=np.zeros((14, 3)), joint_set="shelf14")]).joints_array()
    with pytest.raises(PeopleError, match="stamp_ns must be an int"):
        PeopleFrame(7, "now")
