"""The repo root is a real ament_python package: colcon builds it and `ros2 run` would find `refiner`."""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def test_package_xml_is_format3_ament_python_with_exec_depends():
    root = ET.parse(REPO / "package.xml").getroot()
    assert root.tag == "package" and root.get("format") == "3"
    assert root.findtext("name") == "avatarpose_ros"
    assert root.find("export/build_type").text == "ament_python"
    deps = {e.text for e in root.findall("exec_depend")}
    for needed in ("rclpy", "sensor_msgs", "visualization_msgs", "tf2_msgs", "avatarpose_msgs", "launch_ros"):
        assert needed in deps, needed
    assert (REPO / "resource" / "avatarpose_ros").is_file()


@pytest.mark.skipif(shutil.which("colcon") is None, reason="colcon is not installed (pip install colcon-core colcon-ros)")
def test_colcon_build_installs_refiner_where_ros2_run_looks(tmp_path):
    cmd = [
        "colcon", "--log-base", str(tmp_path / "log"), "build",
        "--base-paths", str(REPO), "--packages-select", "avatarpose_ros",
        "--build-base", str(tmp_path / "build"), "--install-base", str(tmp_path / "install"),
    ]
    done = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    prefix = tmp_path / "install" / "avatarpose_ros"
    refiner = prefix / "lib" / "avatarpose_ros" / "refiner"
    assert refiner.is_file() and os.access(refiner, os.X_OK)
    assert (prefix / "share" / "ament_index" / "resource_index" / "packages" / "avatarpose_ros").is_file()
    assert (prefix / "share" / "avatarpose_ros" / "package.xml").is_file()
    assert sorted(p.name for p in (prefix / "share" / "avatarpose_msgs" / "msg").glob("*.msg"))
    hri = sorted(p.name for p in (prefix / "share" / "avatarpose_ros" / "hri_msgs" / "msg").glob("*.msg"))
    assert hri == ["IdsList.msg", "NormalizedPointOfInterest2D.msg", "Skeleton2D.msg"]
    assert not (prefix / "share" / "hri_msgs").exists()  # our copies never pose as the real package

    site = next((prefix / "lib").glob("python3*/site-packages"))
    env = dict(os.environ, PYTHONPATH=f"{site}{os.pathsep}{os.environ.get('PYTHONPATH', '')}",
               AMENT_PREFIX_PATH=str(prefix))
    where = subprocess.run([sys.executable, "-c", "import avatarpose_ros, avatarpose_core; "
                            "print(avatarpose_ros.__file__); print(avatarpose_core.__file__); "
                            "from avatarpose_core.rosmsg.typestore import find_msg_dir; print(find_msg_dir('hri_msgs'))"],
                           capture_output=True, text=True, env=env, cwd=tmp_path, timeout=120)
    assert all(Path(line).is_relative_to(prefix) for line in where.stdout.split()), where.stdout  # the installed copy
    help_run = subprocess.run([sys.executable, str(refiner), "--help"], capture_output=True, text=True,
                              env=env, timeout=120)
    assert help_run.returncode == 0, help_run.stderr
    assert "--bag" in help_run.stdout


def test_shipped_code_never_reaches_into_tests():
    """tests/ is not installed: shipped modules must neither extend sys.path nor import a test module."""
    import ast

    for package in ("avatarpose_core", "avatarpose_ros"):
        for path in sorted((REPO / package).rglob("*.py")):
            tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
            for node in ast.walk(tree):
                if isinstance(node, ast.Attribute) and node.attr == "path" and getattr(node.value, "id", "") == "sys":
                    raise AssertionError(f"{path.relative_to(REPO)}:{node.lineno} touches sys.path")
                names = ([a.name for a in node.names] if isinstance(node, ast.Import)
                         else [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
                for name in names:
                    top = name.split(".")[0]
                    assert top != "tests" and not top.startswith(("test_", "conftest", "ros_")), \
                        f"{path.relative_to(REPO)}:{node.lineno} imports {name}"
