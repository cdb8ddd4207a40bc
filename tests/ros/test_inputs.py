"""The other ways in: compressed images, an upstream tracker's people instead of keypoints, a calibration
folder instead of camera_info + /tf_static, and --copy-inputs."""
from __future__ import annotations

import numpy as np

from avatarpose_core.rosmsg import BagReader, people_from_msg
from avatarpose_ros.config import RefinerConfig
from avatarpose_ros.transports.bag import run_bag

from ros_bagtools import keep, keypoints_only, rewrite_bag

FAST = RefinerConfig(preset="joints", window=16, stride=16)


def test_compressed_images_are_decoded(sample_bag, tmp_path):
    from avatarpose_core.rosmsg import image_to_rgb, rgb_to_compressed

    def compress(topic, stamp, msg):
        if topic.endswith("/image_raw"):
            yield topic + "/compressed", stamp, rgb_to_compressed(image_to_rgb(msg), stamp, msg.header.frame_id)
        elif not topic.endswith("/mask"):
            yield topic, stamp, msg

    bad = rewrite_bag(sample_bag, tmp_path / "in", compress)
    run = run_bag(bad, tmp_path / "out", FAST.replace(image_topic="image_raw/compressed", use_masks=False),
                  progress=False)
    assert run.warnings == [] and len(run.results) == 16
    with BagReader(run.output) as out:
        assert out.topics["/avatarpose/overlay"].count == 16


def test_upstream_tracker_people_replace_the_keypoints(sample_bag, tmp_path):
    def tracker(topic, stamp, msg):
        if topic == "/groundtruth/people":
            yield "/tracker/people", stamp, msg
        yield topic, stamp, msg

    src = rewrite_bag(sample_bag, tmp_path / "in", keypoints_only(tracker))
    run = run_bag(src, tmp_path / "out", FAST.replace(people_in_topic="/tracker/people"), progress=False)
    assert len(run.results) == 16
    with BagReader(src) as bag:
        truth = [people_from_msg(m) for _, _, _, m in bag.messages(["/groundtruth/people"])]
    for got, want in zip(run.results, truth):
        np.testing.assert_allclose(got.joints_array(), want.joints_array())
    assert run.scores["init"].mpjpe_m < 1e-9 and run.scores["init"].all_found


def test_calibration_folder_instead_of_camera_info_and_tf(sample_bag, tmp_path):
    from avatarpose_core.cameras import write_opencv_calibration
    from avatarpose_core.rosmsg import cameras_from_ros

    with BagReader(sample_bag) as bag:
        infos = {t.split("/")[1]: m for t, _, _, m in bag.messages([f"/cam{i}/camera_info" for i in range(4)])}
        tf = [m for _, _, _, m in bag.messages(["/tf_static"])]
    cams = tmp_path / "calib"
    cams.mkdir()
    write_opencv_calibration(cameras_from_ros(infos, tf), cams / "intri.yml", cams / "extri.yml")
    src = rewrite_bag(sample_bag, tmp_path / "in", keypoints_only(
        lambda t, s, m: [] if t.endswith("camera_info") or t == "/tf_static" else keep(t, s, m)))
    run = run_bag(src, tmp_path / "out", FAST.replace(calibration=str(cams), cameras=["cam0", "cam1", "cam2", "cam3"]),
                  progress=False)
    assert len(run.results) == 16 and all(len(f.people) == 2 for f in run.results)


def test_copy_inputs_keeps_the_input_topics_with_their_qos(sample_bag, tmp_path):
    run = run_bag(sample_bag, tmp_path / "out", FAST, copy_inputs=True, progress=False)
    with BagReader(run.output) as out, BagReader(sample_bag) as src:
        for name, topic in src.topics.items():
            assert out.topics[name].count == topic.count and out.topics[name].qos == topic.qos, name


def test_sqlite3_bags_are_read_too(sample_bag, tmp_path):
    src = rewrite_bag(sample_bag, tmp_path / "in", keypoints_only(keep), storage="sqlite3")
    assert next(src.glob("*.db3"))
    run = run_bag(src, tmp_path / "out", FAST, progress=False)
    assert len(run.results) == 16 and run.scores["init"] is None  # joints preset: no SMPL joints to compare


def test_offline_mode_is_one_window_of_the_whole_bag(sample_bag, tmp_path):
    run = run_bag(sample_bag, tmp_path / "out", FAST.replace(window=4, stride=4, offline=True), progress=False)
    assert [w.frames for w in run.pipeline.stats.windows] == [16]
    assert len(run.results) == 16
