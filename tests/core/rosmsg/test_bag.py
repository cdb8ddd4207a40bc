"""BagWriter / BagReader: rosbag2 v8 bags with real QoS, readable by rosbags and by Foxglove's decoder."""

import os
import shutil
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader

from avatarpose_core.rosmsg import BagError, BagReader, BagWriter
from avatarpose_core.rosmsg.bag import _interrupts_deferred

from rosmsg_samples import image_msg, keypoints_msg, people_msg, tf_static_msg

FRAMES = 5


def read_with_foxglove(mcap_path):
    """(topic, schema encoding, decoded message) of every message, by Foxglove's mcap + mcap_ros2 only."""
    with open(mcap_path, "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        return [(ch.topic, schema.encoding, msg) for schema, ch, _, msg in reader.iter_decoded_messages()]


def write_sample_bag(store, path, storage="mcap"):
    """A bag with each of our types and the standard ones we publish: 5 frames at 10 Hz."""
    with BagWriter(path, storage=storage, typestore=store) as bag:
        bag.add_topic("/tf_static", "tf2_msgs/msg/TFMessage", qos="static")
        bag.add_topic("/cam0/image_raw", "sensor_msgs/msg/Image", qos="sensor_data")
        bag.add_topic("/cam0/keypoints", "avatarpose_msgs/msg/PersonKeypoints2DArray", qos="reliable")
        bag.add_topic("/groundtruth/people", "avatarpose_msgs/msg/SMPLPersonArray", qos="reliable")
        bag.write("/tf_static", 0, tf_static_msg(store))
        for i in range(FRAMES):
            stamp = 10**9 + i * 10**8
            # written out of time order on purpose: the reader must give time order
            bag.write("/groundtruth/people", stamp, people_msg(store, stamp, track_id=i))
            bag.write("/cam0/keypoints", stamp, keypoints_msg(store, stamp))
            bag.write("/cam0/image_raw", stamp - 1, image_msg(store, stamp - 1, value=i))


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_written_bag_reads_back_in_time_order_with_topics_and_counts(store, tmp_path, storage):
    write_sample_bag(store, tmp_path / "bag", storage)
    with BagReader(tmp_path / "bag") as bag:
        assert bag.damage is None
        assert {n: (t.msgtype, t.count) for n, t in bag.topics.items()} == {
            "/cam0/image_raw": ("sensor_msgs/msg/Image", FRAMES),
            "/cam0/keypoints": ("avatarpose_msgs/msg/PersonKeypoints2DArray", FRAMES),
            "/groundtruth/people": ("avatarpose_msgs/msg/SMPLPersonArray", FRAMES),
            "/tf_static": ("tf2_msgs/msg/TFMessage", 1),
        }
        everything = list(bag.messages())
        stamps = [m.stamp_ns for m in everything]
        assert stamps == sorted(stamps) and len(everything) == 3 * FRAMES + 1
        people = list(bag.messages(["/groundtruth/people"]))
        assert [m.msg.people[0].track_id for m in people] == list(range(FRAMES))
        np.testing.assert_array_equal(people[0].msg.people[0].betas, np.arange(10, dtype=np.float32))
        assert people[0].msg.people[0].joints[23].x == 23.0
        images = list(bag.messages("/cam0/image_raw", start_ns=10**9, stop_ns=10**9 + 2 * 10**8))
        assert [int(m.msg.data[0]) for m in images] == [1, 2]
        with pytest.raises(BagError, match="no topic /nope"):
            list(bag.messages(["/nope"]))


def test_metadata_is_version_8_with_real_qos_per_topic(store, tmp_path):
    write_sample_bag(store, tmp_path / "bag")
    info = yaml.safe_load((tmp_path / "bag" / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["version"] == 8 and info["storage_identifier"] == "mcap"
    qos = {t["topic_metadata"]["name"]: yaml.safe_load(t["topic_metadata"]["offered_qos_profiles"])[0]
           for t in info["topics_with_message_count"]}
    # v8 enums: reliability 1 reliable / 2 best effort; durability 1 transient_local / 2 volatile
    assert (qos["/cam0/image_raw"]["reliability"], qos["/cam0/image_raw"]["durability"]) == (2, 2)
    assert qos["/cam0/image_raw"]["depth"] == 5
    assert (qos["/tf_static"]["reliability"], qos["/tf_static"]["durability"], qos["/tf_static"]["depth"]) == (1, 1, 1)
    assert (qos["/groundtruth/people"]["reliability"], qos["/groundtruth/people"]["durability"]) == (1, 2)


def test_foxglove_decoder_reads_our_custom_types_without_rosbags(store, tmp_path):
    write_sample_bag(store, tmp_path / "bag")
    seen = {}
    for topic, encoding, msg in read_with_foxglove(tmp_path / "bag" / "bag.mcap"):
        seen.setdefault(topic, []).append(msg)
        assert encoding == "ros2msg"
    assert {k: len(v) for k, v in seen.items()} == {
        "/tf_static": 1, "/cam0/image_raw": FRAMES, "/cam0/keypoints": FRAMES, "/groundtruth/people": FRAMES}
    person = seen["/groundtruth/people"][2].people[0]
    assert (person.track_id, person.body_model, person.joint_set) == (2, "smpl", "smpl24")
    assert list(person.betas) == list(range(10)) and len(person.body_pose) == 69
    kp = seen["/cam0/keypoints"][0]
    assert (kp.skeleton, kp.image_width, kp.people[0].person_id, list(kp.people[0].y)[:3]) == ("coco17", 32, 2, [0, 2, 4])
    assert seen["/tf_static"][0].transforms[0].child_frame_id == "cam0_optical_frame"


@pytest.mark.parametrize("interrupt,storage", [(KeyboardInterrupt, "mcap"), (RuntimeError, "mcap"),
                                               (KeyboardInterrupt, "sqlite3")])
def test_a_with_body_that_raises_still_leaves_a_complete_bag(store, tmp_path, interrupt, storage):
    path = tmp_path / "bag"
    with pytest.raises(interrupt):
        with BagWriter(path, storage=storage, typestore=store) as bag:
            for i in range(10):
                bag.write("/groundtruth/people", i * 10**8, people_msg(store, i * 10**8, track_id=i))
                if i == 6:
                    raise interrupt("stopped mid-recording")
    assert (path / "metadata.yaml").is_file()
    with AnyReader([path]) as reader:  # plain rosbags, no help from our reader
        conns = [c for c in reader.connections if c.topic == "/groundtruth/people"]
        ids = [reader.deserialize(raw, c.msgtype).people[0].track_id for c, _, raw in reader.messages(conns)]
    assert ids == list(range(7))
    if storage == "mcap":
        assert [m.people[0].track_id for _, _, m in read_with_foxglove(path / "bag.mcap")] == list(range(7))
    with BagReader(path) as bag:
        assert bag.damage is None and bag.topics["/groundtruth/people"].count == 7


_RECORDER = """
import signal
import sys
import numpy as np
signal.signal(signal.SIGINT, signal.default_int_handler)  # a recorder handles Ctrl-C, whatever it inherited
from avatarpose_core.rosmsg import BagWriter, rgb_to_image
image = np.zeros((240, 320, 3), np.uint8)
with BagWriter(sys.argv[1], storage=sys.argv[2]) as bag:
    i = 0
    while True:
        image[0, 0, 0] = i % 256
        bag.write("/cam0/image_raw", i, rgb_to_image(image, i, "cam0_optical_frame"))
        i += 1
        if i == 20:
            print("recording", flush=True)
"""


def test_ctrl_c_on_a_real_recording_process_leaves_a_complete_bag(tmp_path):
    path = tmp_path / "bag"
    proc = subprocess.Popen([sys.executable, "-c", _RECORDER, str(path), "mcap"], stdout=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN))  # as a background shell does
    try:
        assert proc.stdout.readline().strip() == "recording"
        time.sleep(0.3)
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode != 0  # it was interrupted, not finished
    with BagReader(path) as bag:
        assert bag.damage is None
        stamps = [m.stamp_ns for m in bag.messages()]
        assert bag.topics["/cam0/image_raw"].count == len(stamps) >= 20
    assert stamps == list(range(len(stamps)))  # nothing lost or half-written before the interrupt


@pytest.fixture
def ctrl_c_raises():
    """Python's Ctrl-C handler for one test, whatever this process inherited (SIG_IGN from a background shell)."""
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)


def test_ctrl_c_inside_a_write_is_raised_after_the_record_is_complete(ctrl_c_raises):
    finished = []
    with pytest.raises(KeyboardInterrupt):
        with _interrupts_deferred():
            signal.raise_signal(signal.SIGINT)
            finished.append(True)  # still runs: the interrupt waits for the block's end
    assert finished == [True]
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_writer_refuses_to_overwrite_and_bad_input_is_named(store, tmp_path):
    (tmp_path / "bag").mkdir()
    with pytest.raises(BagError, match="exists already"):
        BagWriter(tmp_path / "bag")
    with pytest.raises(BagError, match="unknown storage 'rosbag1'"):
        BagWriter(tmp_path / "new", storage="rosbag1")
    with BagWriter(tmp_path / "new", typestore=store) as bag:
        with pytest.raises(BagError, match="/x.*'pkg/msg/Nope' is not in the typestore"):
            bag.add_topic("/x", "pkg/msg/Nope")
        with pytest.raises(BagError, match="/cam0/image_raw.*stamp"):
            bag.write("/cam0/image_raw", -5, image_msg(store, 0))
        with pytest.raises(BagError, match="/p has type avatarpose_msgs/msg/SMPLPersonArray"):
            bag.write("/p", 0, people_msg(store, 0))
            bag.write("/p", 1, image_msg(store, 1))
    with BagReader(tmp_path / "new") as bag:  # the failed writes left nothing behind
        assert {n: t.count for n, t in bag.topics.items()} == {"/p": 1}


def test_truncated_mcap_yields_the_intact_messages_and_says_so(store, tmp_path):
    path = tmp_path / "bag"
    with BagWriter(path, typestore=store) as bag:  # 12 images of 230 kB: chunks close every 1 MiB
        for i in range(12):
            bag.write("/cam0/image_raw", i * 10**8, image_msg(store, i * 10**8, width=320, height=240, value=i))
    mcap = path / "bag.mcap"
    with mcap.open("r+b") as fh:
        fh.truncate(int(os.path.getsize(mcap) * 0.7))
    with BagReader(path) as bag:
        assert "bag.mcap" in bag.damage and "truncated" in bag.damage
        values = [int(m.msg.data[0]) for m in bag.messages()]
    assert 4 <= len(values) < 12 and values == list(range(len(values)))
    (path / "metadata.yaml").unlink()  # and with the metadata gone as well
    with BagReader(path) as bag:
        assert "metadata.yaml is missing" in bag.damage
        assert [int(m.msg.data[0]) for m in bag.messages()] == values


def test_missing_metadata_is_rebuilt_from_the_storage_file(store, tmp_path):
    for storage in ("mcap", "sqlite3"):
        path = tmp_path / storage
        write_sample_bag(store, path, storage)
        (path / "metadata.yaml").unlink()
        with BagReader(path) as bag:
            assert "metadata.yaml is missing" in bag.damage
            assert bag.topics["/groundtruth/people"].count == FRAMES
            assert len(list(bag.messages(["/groundtruth/people"]))) == FRAMES


def test_unreadable_inputs_give_a_bag_error_naming_the_file(store, tmp_path):
    garbage = np.random.default_rng(0).integers(0, 256, 4096, dtype=np.uint8).tobytes()
    (tmp_path / "junk.mcap").write_bytes(garbage)
    with pytest.raises(BagError, match="junk.mcap is not an MCAP file"):
        BagReader(tmp_path / "junk.mcap").open()
    (tmp_path / "junk.db3").write_bytes(garbage)
    with pytest.raises(BagError, match="junk.db3"):
        BagReader(tmp_path / "junk.db3").open()
    (tmp_path / "plain").mkdir()
    (tmp_path / "plain" / "notes.txt").write_text("hello")
    with pytest.raises(BagError, match="plain is not a rosbag2 bag"):
        BagReader(tmp_path / "plain").open()
    with pytest.raises(BagError, match="does not exist"):
        BagReader(tmp_path / "absent")
    bag = tmp_path / "bag"
    write_sample_bag(store, bag)
    (bag / "bag.mcap").write_bytes(b"\x89MCAP0\r\n" + garbage)  # right magic, garbage after it
    with pytest.raises(BagError, match="bag.mcap: no readable channel"):
        BagReader(bag).open()
    shutil.rmtree(bag)
    write_sample_bag(store, bag)
    (bag / "metadata.yaml").write_text("rosbag2_bagfile_information: [unclosed")
    with BagReader(bag) as reader:  # bad YAML: the storage file still reads
        assert "metadata.yaml" in reader.damage and reader.topics["/tf_static"].count == 1


@pytest.mark.parametrize("distro", ["iron", "jazzy", "kilted"])
def test_bags_of_other_distros_embed_their_definitions(tmp_path, distro):
    from avatarpose_core.rosmsg import get_typestore

    store = get_typestore(distro)
    with BagWriter(tmp_path / "bag", typestore=store) as bag:
        bag.write("/groundtruth/people", 3, people_msg(store, 3, track_id=9))
        bag.write("/cam0/image_raw", 4, image_msg(store, 4))
    with BagReader(tmp_path / "bag") as bag:
        assert [m.msg.people[0].track_id for m in bag.messages(["/groundtruth/people"])] == [9]
    assert [m.people[0].track_id for _, _, m in read_with_foxglove(tmp_path / "bag" / "bag.mcap")
            if hasattr(m, "people")] == [9]
