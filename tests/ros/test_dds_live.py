"""Live over plain DDS across processes on loopback: one process publishes the sample bag as ROS 2 topics,
the refiner subscribes and publishes, a third process receives the SMPL arrays and the markers."""
from __future__ import annotations

import json
import queue
import subprocess
import sys
import threading
import time

import pytest

from avatarpose_core.rosmsg import BagReader, get_typestore, rgb_to_image
from ros_dds_ids import domain_id

pytest.importorskip("cyclonedds")
CAMERAS = "cam0,cam1,cam2,cam3"


def _lines(stream) -> queue.Queue:
    q: queue.Queue = queue.Queue()
    threading.Thread(target=lambda: [q.put(line) for line in stream], daemon=True).start()
    return q


def _wait_line(q: queue.Queue, predicate, timeout: float) -> str:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            line = q.get(timeout=max(0.01, deadline - time.monotonic()))
        except queue.Empty:
            break
        if predicate(line):
            return line
    raise AssertionError("timed out waiting for a line")


def test_bag_published_over_dds_is_refined_live_and_received_by_a_third_process(sample_bag, loopback_env):
    domain = str(domain_id(1))
    py = sys.executable
    common = ["--domain", domain, "--loopback"]
    with BagReader(sample_bag) as bag:
        stamps = [s for _, _, s, _ in bag.messages(["/cam0/keypoints"])]
    refiner = subprocess.Popen([py, "-m", "avatarpose_ros.cli", "--dds", *common, "--cameras", CAMERAS,
                                "--preset", "joints", "--window", "4", "--stride", "4", "--sensor-qos", "reliable", "--idle-exit", "2",
                                "--duration", "100"], env=loopback_env, stderr=subprocess.PIPE, text=True)
    listener = subprocess.Popen([py, "-m", "avatarpose_ros.tools.listen", *common, "--json", "--wait-for", "1", "--depth", "100",
                                 "--count", str(len(stamps)), "--timeout", "100"],
                                env=loopback_env, stdout=subprocess.PIPE, text=True)
    try:
        lines, log_lines = _lines(listener.stdout), _lines(refiner.stderr)
        ready = json.loads(_wait_line(lines, lambda s: '"ready"' in s, timeout=60))
        assert ready["ready"], "the listener never matched the refiner's publisher"
        # discovery is per direction: wait until the refiner's writer knows the listener too
        _wait_line(log_lines, lambda s: "/avatarpose/people: 1 subscriber(s) matched" in s, timeout=30)
        play = subprocess.run([py, "-m", "avatarpose_ros.tools.play_bag", str(sample_bag), *common,
                               "--wait-for", "1", "--wait", "30", "--reliable"], env=loopback_env, capture_output=True,
                              text=True, timeout=100)
        assert play.returncode == 0, play.stderr
        refiner.wait(timeout=60)
        try:
            listener.wait(timeout=20)
        except subprocess.TimeoutExpired:
            pass
        received = _drain(lines)
        log = "".join(_drain_text(log_lines))
        seen = sorted(m["stamp_ns"] % 10**9 // 10**6 for m in received if m["topic"] == "/avatarpose/people")
        assert listener.returncode == 0, f"listener got people at ms {seen}; refiner log:\n{log}\nplay: {play.stdout}"
        assert refiner.returncode == 0, log
    finally:
        for proc in (refiner, listener):
            if proc.poll() is None:
                proc.kill()
    people = [m for m in received if m["topic"] == "/avatarpose/people"]
    markers = [m for m in received if m["topic"] == "/avatarpose/markers"]
    assert [m["stamp_ns"] for m in people] == stamps  # every frame, stamped with its input stamp
    assert all(sorted(p["track_id"] for p in m["people"]) == [0, 1] for m in people)
    assert all(len(p["joints"]) == 25 for m in people for p in m["people"])
    assert sorted(m["stamp_ns"] for m in markers) == stamps
    assert all(m["namespaces"] == ["person_0", "person_1"] for m in markers)
    assert "per-window latency" in log and "0 windows dropped" in log


def _drain_text(q: queue.Queue) -> list[str]:
    out = []
    while True:
        try:
            out.append(q.get(timeout=1.0))
        except queue.Empty:
            return out


def _drain(q: queue.Queue) -> list[dict]:
    out = []
    while True:
        try:
            line = q.get(timeout=1.0)
        except queue.Empty:
            return out
        if line.startswith("{") and '"ready"' not in line:
            out.append(json.loads(line))


def test_cdr_bytes_cross_dds_unchanged_in_process(loopback_env):
    """The carrier hands rosbags' CDR to DDS and back byte for byte (an image large enough to fragment)."""
    import numpy as np
    from avatarpose_ros.transports.dds_node import DdsNode

    store = get_typestore()
    node = DdsNode(domain_id(2), loopback=True)
    got: queue.Queue = queue.Queue()
    try:
        node.publisher("/cam9/image_raw", "sensor_msgs/msg/Image", "reliable")
        node.subscribe("/cam9/image_raw", "sensor_msgs/msg/Image", lambda t, m: got.put(m), qos="reliable")
        node.spin()
        deadline = time.monotonic() + 20
        while node.matched_subscribers("/cam9/image_raw") < 1 and time.monotonic() < deadline:
            time.sleep(0.02)
        rgb = np.random.default_rng(1).integers(0, 255, (480, 640, 3), dtype=np.uint8)
        sent = rgb_to_image(rgb, 1_700_000_000_123_456_789, "cam9_optical_frame")
        node.publish("/cam9/image_raw", sent)
        msg = got.get(timeout=20)
    finally:
        node.close()
    assert bytes(store.serialize_cdr(msg, "sensor_msgs/msg/Image")) == bytes(store.serialize_cdr(sent, "sensor_msgs/msg/Image"))


def _to_idl(store, msg, msgtype):
    """A rosbags message as an instance of the generated cyclonedds type (field by field)."""
    import numpy as np
    from rosbags.interfaces import Nodetype
    from avatarpose_ros.transports.dds_wire import _idl_struct

    def conv(value, kind, spec):
        if kind == Nodetype.BASE:
            return value.item() if hasattr(value, "item") else value
        if kind == Nodetype.NAME:
            return _to_idl(store, value, spec)
        (sub_kind, sub_spec), _ = spec
        if sub_kind == Nodetype.BASE and sub_spec[0] != "string":
            return [x.item() for x in np.asarray(value)]
        return [conv(x, sub_kind, sub_spec) for x in value]

    fields = {name: conv(getattr(msg, name), kind, spec) for name, (kind, spec) in store.fielddefs[msgtype][1]}
    return _idl_struct(store, msgtype, False)(**fields)


def test_generated_dds_types_serialise_byte_identical_to_rosbags(sample_bag, replay):
    """cyclonedds' own XCDR1 serialisation of the generated types equals rosbags' CDR, for every input
    and output type: the layouts on the wire are ROS 2's."""
    store = get_typestore()
    checked = set()
    for bag_path in (sample_bag, replay.output):
        with BagReader(bag_path) as bag:
            for _, msgtype, _, msg in bag.messages():
                if msgtype in checked:
                    continue
                checked.add(msgtype)
                ours = bytes(_to_idl(store, msg, msgtype).serialize(use_version_2=False))
                assert ours == bytes(store.serialize_cdr(msg, msgtype)), msgtype
    assert len(checked) == 7  # Image, CameraInfo, TFMessage, both keypoints/people arrays, markers, diagnostics


def test_a_rep155_detector_over_dds_is_followed_as_its_bodies_appear(sample_bag, loopback_env, tmp_path):
    """The sample bag's detections as a REP-155 detector publishes them, played twice over DDS: the refiner
    subscribes to each body's Skeleton2D topic when a tracked list first names it, so by the second pass
    every frame has both people."""
    from ros_bagtools import as_rep155_detector, keypoints_only, rewrite_bag

    src = rewrite_bag(sample_bag, tmp_path / "hri", keypoints_only(as_rep155_detector()))
    (tmp_path / "params.yaml").write_text("use_images: false\nuse_masks: false\n")  # keypoints alone
    domain = str(domain_id(3))
    py = sys.executable
    common = ["--domain", domain, "--loopback"]
    refiner = subprocess.Popen([py, "-m", "avatarpose_ros.cli", "--dds", *common, "--cameras", CAMERAS,
                                "--config", str(tmp_path / "params.yaml"), "--keypoints-source", "hri", "--preset", "joints", "--window", "4", "--stride", "4",
                                "--sensor-qos", "reliable", "--idle-exit", "2", "--duration", "100"],
                               env=loopback_env, stderr=subprocess.PIPE, text=True)
    listener = subprocess.Popen([py, "-m", "avatarpose_ros.tools.listen", *common, "--json", "--wait-for", "1",
                                 "--depth", "100", "--timeout", "100"], env=loopback_env, stdout=subprocess.PIPE, text=True)
    try:
        lines, log_lines = _lines(listener.stdout), _lines(refiner.stderr)
        assert json.loads(_wait_line(lines, lambda s: '"ready"' in s, timeout=60))["ready"]
        _wait_line(log_lines, lambda s: "/avatarpose/people: 1 subscriber(s) matched" in s, timeout=30)
        play = subprocess.run([py, "-m", "avatarpose_ros.tools.play_bag", str(src), *common, "--wait-for", "1",
                               "--wait", "30", "--reliable", "--loop", "2", "--rate", "0.5"], env=loopback_env,
                              capture_output=True, text=True, timeout=100)
        assert play.returncode == 0, play.stderr
        refiner.wait(timeout=60)
        time.sleep(1.0)
        listener.kill()
        received = _drain(lines)
        log = "".join(_drain_text(log_lines))
        # 3 (input lost) where the first images' bodies came before their topics were subscribed, as it says
        assert refiner.returncode == 0 or (refiner.returncode == 3 and "no Skeleton2D came for tracked bodies" in log), log
    finally:
        for proc in (refiner, listener):
            if proc.poll() is None:
                proc.kill()
    with BagReader(sample_bag) as bag:
        stamps = [s for _, _, s, _ in bag.messages(["/cam0/keypoints"])]
    span = stamps[-1] - stamps[0] + (stamps[1] - stamps[0])
    people = {m["stamp_ns"]: m["people"] for m in received if m["topic"] == "/avatarpose/people"}
    second = [people.get(s + span) for s in stamps]
    assert all(p is not None and len(p) == 2 for p in second), (sorted(people), log)
