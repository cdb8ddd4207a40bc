"""Typestores with our types, found at run time from the .msg files."""

import sys
from pathlib import Path

import numpy as np
import pytest

from avatarpose_core.rosmsg import RosMsgError, get_typestore
from avatarpose_core.rosmsg import typestore as ts_mod

MSG_DIR = Path(__file__).resolve().parents[3] / "msg_defs" / "avatarpose_msgs" / "msg"


@pytest.mark.parametrize("distro", ["humble", "iron", "jazzy", "kilted"])
def test_every_distro_has_our_types_and_the_standard_ones(distro):
    store = get_typestore(distro)
    for name in ts_mod.MESSAGE_NAMES:
        assert f"avatarpose_msgs/msg/{name}" in store.types
    for std in ("sensor_msgs/msg/Image", "sensor_msgs/msg/CameraInfo", "tf2_msgs/msg/TFMessage",
                "visualization_msgs/msg/MarkerArray"):
        assert std in store.types
    assert get_typestore(distro) is store  # cached


def test_unknown_distro_is_refused_by_name():
    with pytest.raises(RosMsgError, match="'rolling'.*humble, iron, jazzy, kilted"):
        get_typestore("rolling")


def test_custom_message_round_trips_through_cdr():
    store = get_typestore()
    T = store.types
    person = T[ts_mod.SMPL_PERSON](
        track_id=4, body_model="smpl", betas=np.arange(10, dtype=np.float32),
        global_orient=np.array([0.1, 0.2, 0.3], np.float32), body_pose=np.linspace(-1, 1, 69, dtype=np.float32),
        transl=np.array([1.0, 2.0, 0.9], np.float32), joint_set="smpl24",
        joints=[T["geometry_msgs/msg/Point"](x=0.5, y=-1.0, z=1.25)], joint_confidence=np.array([0.7], np.float32),
        confidence=0.9,
    )
    header = T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=3, nanosec=5), frame_id="world")
    msg = T[ts_mod.SMPL_PERSON_ARRAY](header=header, people=[person])
    back = store.deserialize_cdr(store.serialize_cdr(msg, ts_mod.SMPL_PERSON_ARRAY), ts_mod.SMPL_PERSON_ARRAY)
    got = back.people[0]
    assert (back.header.frame_id, got.track_id, got.body_model, got.joint_set) == ("world", 4, "smpl", "smpl24")
    np.testing.assert_array_equal(got.body_pose, person.body_pose)
    assert got.joints[0].z == 1.25


def test_ament_prefix_path_wins_then_sys_prefix_then_source_tree(tmp_path, monkeypatch):
    installed = tmp_path / "ros" / "share" / "avatarpose_msgs" / "msg"
    installed.mkdir(parents=True)
    for f in MSG_DIR.glob("*.msg"):
        (installed / f.name).write_text(f.read_text())
    monkeypatch.setenv("AMENT_PREFIX_PATH", f"{tmp_path / 'empty'}:{tmp_path / 'ros'}")
    assert ts_mod.find_msg_dir() == installed
    searched = ts_mod.msg_search_path()
    assert searched[:2] == [tmp_path / "empty" / "share/avatarpose_msgs/msg", installed]
    assert searched[2:] == [Path(sys.prefix) / "share/avatarpose_msgs/msg", MSG_DIR]
    monkeypatch.delenv("AMENT_PREFIX_PATH")
    assert ts_mod.find_msg_dir() in (Path(sys.prefix) / "share/avatarpose_msgs/msg", MSG_DIR)


def test_missing_definitions_error_lists_every_place_searched(tmp_path, monkeypatch):
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(tmp_path / "a"))
    monkeypatch.setattr(ts_mod, "_SOURCE_TREE_MSG_DIR", tmp_path / "src")
    monkeypatch.setattr(ts_mod.sys, "prefix", str(tmp_path / "venv"))
    with pytest.raises(RosMsgError) as err:
        ts_mod.find_msg_dir()
    for place in (tmp_path / "a", tmp_path / "src", tmp_path / "venv"):
        assert str(place) in str(err.value)


def test_broken_definition_names_the_file(tmp_path):
    for f in MSG_DIR.glob("*.msg"):
        (tmp_path / f.name).write_text(f.read_text())
    (tmp_path / "SMPLPerson.msg").write_text("float32[ broken\n")
    with pytest.raises(RosMsgError, match="SMPLPerson.msg"):
        ts_mod.read_msg_types(tmp_path)
