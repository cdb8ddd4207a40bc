"""One tree, two ways in: `pip install .` for users without ROS, `colcon build` (ament_python) for ROS users."""
from glob import glob
from os.path import isfile

from setuptools import find_packages, setup

PACKAGE = "avatarpose_ros"


def files(pattern: str) -> list[str]:
    """Plain files only: a __pycache__ folder beside a launch file must not break the install."""
    return sorted(p for p in glob(pattern) if isfile(p))


setup(
    name=PACKAGE,
    version="0.1.0",
    description="AvatarPose: multi-view multi-person 3D pose refinement with implicit avatars, for ROS 2",
    license="Apache-2.0",
    python_requires=">=3.10",
    packages=find_packages(include=["avatarpose_core", "avatarpose_core.*", "avatarpose_ros", "avatarpose_ros.*"]),
    package_data={"avatarpose_core": ["body/data/*.npz", "body/data/NOTICE*", "avatar/csrc/*", "synth/data/*.json"]},
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/launch", files("launch/*.launch.py")),
        (f"share/{PACKAGE}/config", files("config/*")),
        ("share/avatarpose_msgs/msg", glob("msg_defs/avatarpose_msgs/msg/*.msg")),
        # copies of ROS4HRI's hri_msgs definitions for decoding (msg_defs/hri_msgs/NOTICE); never share/hri_msgs
        ("share/avatarpose_ros/hri_msgs/msg", glob("msg_defs/hri_msgs/msg/*.msg")),
        ("share/avatarpose_ros/hri_msgs", ["msg_defs/hri_msgs/NOTICE"]),
    ],
    install_requires=[
        "numpy>=1.24",
        "scipy>=1.10",
        "torch>=2.1",
        "opencv-python-headless>=4.8",
        "smplx>=0.1.28",
        "trimesh>=4.0",
        "rosbags>=0.11,<0.12",
        "mcap>=1.1",
        "mcap-ros2-support>=0.5",
        "pyyaml>=6",
        "tqdm>=4.60",
        "numba>=0.61",
        "motmetrics>=1.4",
    ],
    extras_require={
        "dds": ["cyclonedds==11.0.1"],
        "test": ["pytest>=7", "colcon-core", "colcon-ros", "colcon-python-setup-py", "cyclonedds==11.0.1"],
    },
    entry_points={
        "console_scripts": [
            "refiner = avatarpose_ros.cli:main",
        ],
    },
    zip_safe=True,
)
