"""Bad input: each problem gets a clear message naming the topic, camera or file, and every output that
can still be produced is produced (the "joints" preset keeps these runs fast)."""
from __future__ import annotations

import numpy as np
import pytest

from avatarpose_core.rosmsg import BagReader, people_from_msg
from avatarpose_ros.config import RefinerConfig
from avatarpose_ros.errors import RefinerError
from avatarpose_ros.transports.bag import run_bag

from ros_bagtools import keep, keypoints_only, rewrite_bag

FAST = RefinerConfig(preset="joints", window=16, stride=16)
FRAMES = 16


def people_stamps(bag_path):
    with BagReader(bag_path) as bag:
        return [people_from_msg(m).stamp_ns for _, _, _, m in bag.messages(["/avatarpose/people"])]


def bag_stamps(bag_path, topic="/cam0/keypoints"):
    with BagReader(bag_path) as bag:
        return [s for _, _, s, _ in bag.messages([topic])]


def test_a_missing_topic_leaves_its_camera_out_and_says_so(sample_bag, tmp_path):
    bad = rewrite_bag(sample_bag, tmp_path / "bad",
                      keypoints_only(lambda t, s, m: [] if t == "/cam2/keypoints" else keep(t, s, m)))
    run = run_bag(bad, tmp_path / "out", FAST, progress=False)
    assert run.cameras == ["cam0", "cam1", "cam3"]
    assert any("/cam2/keypoints not in the bag" in w and "cam2 left out" in w for w in run.warnings)
    assert len(people_stamps(run.output)) == FRAMES
    assert all(len(f.people) == 2 for f in run.results)


def test_a_camera_that_stops_mid_run_is_dropped_and_the_others_go_on(sample_bag, tmp_path):
    stop = bag_stamps(sample_bag)[6]
    bad = rewrite_bag(sample_bag, tmp_path / "bad",
                      keypoints_only(lambda t, s, m: [] if t.startswith("/cam1/") and s >= stop else keep(t, s, m)))
    run = run_bag(bad, tmp_path / "out", FAST.replace(camera_timeout=0.1), progress=False)
    assert run.pipeline.stats.stopped_cameras == {"cam1": bag_stamps(sample_bag)[5]}
    assert any("camera cam1 stopped" in w and "cam0, cam2, cam3" in w for w in run.warnings)
    assert people_stamps(run.output) == bag_stamps(sample_bag)  # no frame lost around the stop
    late = [f for f in run.results if f.stamp_ns >= stop]
    assert late and all(len(f.people) == 2 for f in late)


def test_a_camera_silent_at_the_very_end_is_dropped_when_the_bag_ends(sample_bag, tmp_path):
    last = bag_stamps(sample_bag)[-3]
    bad = rewrite_bag(sample_bag, tmp_path / "bad",
                      keypoints_only(lambda t, s, m: [] if t.startswith("/cam3/") and s >= last else keep(t, s, m)))
    run = run_bag(bad, tmp_path / "out", FAST, progress=False)
    assert "cam3" in run.pipeline.stats.stopped_cameras
    assert people_stamps(run.output) == bag_stamps(sample_bag)


def test_image_size_not_matching_camera_info_drops_that_image_not_the_frame(sample_bag, tmp_path):
    import cv2
    from avatarpose_core.rosmsg import image_to_rgb, rgb_to_image

    def shrink(topic, stamp, msg):
        if topic == "/cam0/image_raw":
            msg = rgb_to_image(cv2.resize(image_to_rgb(msg), (128, 96)), stamp, msg.header.frame_id)
        yield topic, stamp, msg

    run = run_bag(rewrite_bag(sample_bag, tmp_path / "bad", shrink), tmp_path / "out", FAST, progress=False)
    assert any("/cam0/image_raw" in w and "128x96" in w and "256x192" in w for w in run.warnings)
    assert len(people_stamps(run.output)) == FRAMES and all(len(f.people) == 2 for f in run.results)
    with BagReader(run.output) as out:  # the overlay moved to a camera whose images are usable
        assert {m.header.frame_id for _, _, _, m in out.messages(["/avatarpose/overlay"])} == {"cam1_optical_frame"}


def test_an_unsupported_encoding_is_named_and_the_view_keeps_its_keypoints(sample_bag, tmp_path):
    def yuv(topic, stamp, msg):
        if topic == "/cam1/image_raw":
            msg.encoding = "yuv422"
        yield topic, stamp, msg

    run = run_bag(rewrite_bag(sample_bag, tmp_path / "bad", yuv), tmp_path / "out", FAST, progress=False)
    assert any("/cam1/image_raw" in w and "unsupported image encoding 'yuv422'" in w for w in run.warnings)
    assert len(run.results) == FRAMES and all(len(f.people) == 2 for f in run.results)
    with BagReader(run.output) as out:
        status = [m.status[0] for _, _, _, m in out.messages(["/diagnostics"])]
    assert status[-1].level == 1 and "yuv" not in status[-1].message and "/cam1/image_raw" in status[-1].message


def test_a_truncated_bag_gives_every_frame_before_the_damage(sample_bag, tmp_path):
    import shutil
    bad = tmp_path / "bad"
    shutil.copytree(sample_bag, bad)
    mcap = next(bad.glob("*.mcap"))
    data = mcap.read_bytes()
    mcap.write_bytes(data[: int(len(data) * 0.6)])
    run = run_bag(bad, tmp_path / "out", FAST, progress=False)
    assert run.input_damage and any("damaged" in w for w in run.warnings)
    got = people_stamps(run.output)
    assert 4 <= len(got) < FRAMES and got == bag_stamps(sample_bag)[: len(got)]


def test_a_corrupt_bag_is_refused_naming_the_file_and_nothing_is_written(tmp_path):
    bad = tmp_path / "junk"
    bad.mkdir()
    (bad / "junk.mcap").write_bytes(np.random.default_rng(0).integers(0, 255, 4096, dtype=np.uint8).tobytes())
    with pytest.raises(RefinerError, match="junk"):
        run_bag(bad, tmp_path / "out", FAST, progress=False)
    assert not (tmp_path / "out").exists()


def test_stamps_out_of_order_are_dropped_with_a_count(sample_bag, tmp_path):
    stamps = bag_stamps(sample_bag)

    def swap_frames(messages):  # frame 7's messages arrive before frame 6's
        six = [m for m in messages if m[1] == stamps[6]]
        seven = [m for m in messages if m[1] == stamps[7]]
        rest = [m for m in messages if m[1] not in (stamps[6], stamps[7])]
        head = [m for m in rest if m[1] < stamps[6]]
        return head + seven + six + [m for m in rest if m[1] > stamps[7]]

    run = run_bag(rewrite_bag(sample_bag, tmp_path / "bad", keypoints_only(keep), reorder=swap_frames), tmp_path / "out", FAST,
                  progress=False)
    assert run.pipeline.stats.out_of_order == 1
    assert any("1 frames out of stamp order dropped" in w for w in run.warnings)
    assert people_stamps(run.output) == [s for s in stamps if s != stamps[6]]


def test_an_existing_output_is_never_overwritten(sample_bag, tmp_path):
    (tmp_path / "out").mkdir()
    with pytest.raises(RefinerError, match="exists already"):
        run_bag(sample_bag, tmp_path / "out", FAST, progress=False)


def test_the_full_stage_without_images_or_masks_says_what_it_needs(sample_bag, tmp_path):
    with pytest.raises(RefinerError, match="stage 'full'.*images and union masks"):
        run_bag(sample_bag, tmp_path / "out", FAST.replace(stage="full", use_masks=False), progress=False)
    with pytest.raises(RefinerError, match="unknown refine preset"):
        run_bag(sample_bag, tmp_path / "out", FAST.replace(stage="full", refine_preset="best"), progress=False)
    assert not (tmp_path / "out").exists()


def test_a_crash_mid_run_stops_with_the_reason_and_a_valid_output_bag(sample_bag, tmp_path):
    run = run_bag(sample_bag, tmp_path / "out", RefinerConfig(window=16, body_model=str(tmp_path / "nope.npz")),
                  progress=False)
    assert run.error is not None and "nope.npz" in run.error
    with BagReader(run.output) as out:
        assert out.damage is None and out.topics["/avatarpose/people"].count == 0
