"""Our .msg files are valid ROS 2 interface definitions, checked with the official rosidl parser."""

import json
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[3] / "msg_defs" / "avatarpose_msgs"
SYSTEM_PYTHON = "/usr/bin/python3"

EXPECTED_FIELDS = {
    "SMPLPerson": [
        ("int32", "track_id"), ("string", "body_model"), ("float32[]", "betas"),
        ("float32[3]", "global_orient"), ("float32[69]", "body_pose"), ("float32[3]", "transl"),
        ("string", "joint_set"), ("geometry_msgs/Point[]", "joints"), ("float32[]", "joint_confidence"),
        ("float32", "confidence"),
    ],
    "SMPLPersonArray": [("std_msgs/Header", "header"), ("avatarpose_msgs/SMPLPerson[]", "people")],
    "PersonKeypoints2D": [("int32", "person_id"), ("float32[]", "x"), ("float32[]", "y"), ("float32[]", "score")],
    "PersonKeypoints2DArray": [
        ("std_msgs/Header", "header"), ("string", "skeleton"), ("uint32", "image_width"),
        ("uint32", "image_height"), ("avatarpose_msgs/PersonKeypoints2D[]", "people"),
    ],
}

_PARSE = """
import json, sys
from rosidl_adapter.parser import parse_message_file
out = {}
for path in sys.argv[1:]:
    spec = parse_message_file("avatarpose_msgs", path)
    out[spec.msg_name] = [[str(f.type), f.name, f.default_value] for f in spec.fields]
print(json.dumps(out))
"""


def _rosidl_available() -> bool:
    if not Path(SYSTEM_PYTHON).exists():
        return False
    probe = subprocess.run([SYSTEM_PYTHON, "-c", "import rosidl_adapter.parser"], capture_output=True)
    return probe.returncode == 0


@pytest.mark.skipif(not _rosidl_available(), reason="Debian python3-rosidl (rosidl_adapter) not installed for /usr/bin/python3")
def test_official_rosidl_parser_accepts_every_message():
    files = sorted(str(p) for p in (PKG / "msg").glob("*.msg"))
    run = subprocess.run([SYSTEM_PYTHON, "-c", _PARSE, *files], capture_output=True, text=True, timeout=60)
    assert run.returncode == 0, run.stderr
    parsed = json.loads(run.stdout)
    assert {name: [(t, n) for t, n, _ in fields] for name, fields in parsed.items()} == EXPECTED_FIELDS
    defaults = {(msg, n): d for msg, fields in parsed.items() for _, n, d in fields if d is not None}
    assert defaults == {("SMPLPerson", "joint_set"): "smpl24", ("PersonKeypoints2D", "person_id"): -1}


def test_interface_package_is_declared_for_rosidl():
    root = ET.parse(PKG / "package.xml").getroot()
    assert root.get("format") == "3"
    assert root.findtext("name") == "avatarpose_msgs"
    assert {e.text for e in root.findall("buildtool_depend")} >= {"ament_cmake", "rosidl_default_generators"}
    assert {e.text for e in root.findall("exec_depend")} >= {"rosidl_default_runtime"}
    assert {e.text for e in root.findall("depend")} >= {"std_msgs", "geometry_msgs"}
    assert root.findtext("member_of_group") == "rosidl_interface_packages"
    assert root.find("export").findtext("build_type") == "ament_cmake"


def test_cmake_generates_every_message_file():
    cmake = (PKG / "CMakeLists.txt").read_text()
    assert "rosidl_generate_interfaces" in cmake
    for msg in (PKG / "msg").glob("*.msg"):
        assert f'"msg/{msg.name}"' in cmake, f"{msg.name} missing from CMakeLists.txt"
    assert set(EXPECTED_FIELDS) == {p.stem for p in (PKG / "msg").glob("*.msg")}
