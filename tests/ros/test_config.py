"""Parameters: the shipped YAML file is the dataclass's defaults and loads in both layouts; bad values are
refused naming the file and key; the viewer configs show what the refiner publishes."""
from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

from avatarpose_ros.config import RefinerConfig
from avatarpose_ros.errors import RefinerError
from avatarpose_ros.topics import output_topics

REPO = Path(__file__).resolve().parents[2]


def test_shipped_parameters_file_documents_every_field_at_its_default():
    config = RefinerConfig.from_yaml(REPO / "config" / "refiner.yaml")
    assert config == RefinerConfig(cameras=["cam0", "cam1", "cam2", "cam3"])
    text = (REPO / "config" / "refiner.yaml").read_text()
    for name in RefinerConfig().to_dict():
        assert f"\n    {name}:" in text, name


def test_plain_layout_and_bad_values(tmp_path):
    plain = tmp_path / "p.yaml"
    plain.write_text("window: 8\nstride: 4\ncameras: [cam0, /cam1]\n")
    assert RefinerConfig.from_yaml(plain).cameras == ["cam0", "cam1"]
    for text, match in (("windw: 8\n", "unknown parameter.*windw"), ("window: eight\n", "window must be a number"),
                        ("window: 4\nstride: 8\n", "stride <= window"), ("stage: fancy\n", "stage must be one of"),
                        ("slop: 0\n", "slop must be > 0"), ("publish_tf: 1\n", "publish_tf must be true or false"),
                        ("device: gpu0\n", "not a torch device"), ("[1, 2]\n", "expected a mapping")):
        plain.write_text(text)
        with pytest.raises(RefinerError, match=match) as err:
            RefinerConfig.from_yaml(plain)
        assert str(plain) in str(err.value)


def test_rviz_and_foxglove_show_the_cameras_the_skeletons_and_the_overlay():
    topics = {t.topic for t in output_topics(RefinerConfig()).values()}
    rviz = yaml.safe_load((REPO / "config" / "avatarpose.rviz").read_text())["Visualization Manager"]
    shown = {d["Topic"]["Value"]: d["Class"] for d in rviz["Displays"] if "Topic" in d}
    assert shown["/avatarpose/markers"] == "rviz_default_plugins/MarkerArray"
    assert shown["/avatarpose/overlay"] == shown["/cam0/image_raw"] == "rviz_default_plugins/Image"
    assert rviz["Global Options"]["Fixed Frame"] == RefinerConfig().world_frame
    fox = json.loads((REPO / "config" / "foxglove_layout.json").read_text())
    panels = fox["configById"]
    assert "/avatarpose/markers" in panels["3D!skeletons"]["topics"]
    images = {p["imageMode"]["imageTopic"] for k, p in panels.items() if k.startswith("Image!")}
    assert images == {"/avatarpose/overlay", "/cam0/image_raw", "/cam1/image_raw"}
    assert {"/avatarpose/markers", "/avatarpose/overlay", "/avatarpose/people", "/diagnostics"} <= topics

    def leaves(node):
        return [node] if isinstance(node, str) else leaves(node["first"]) + leaves(node["second"])
    assert sorted(leaves(fox["layout"])) == sorted(panels)


@pytest.mark.skipif(__import__("torch").cuda.is_available(), reason="this machine has a CUDA GPU")
def test_a_cuda_device_without_a_gpu_is_refused_up_front():
    with pytest.raises(RefinerError, match="no CUDA GPU"):
        RefinerConfig(device="cuda")
