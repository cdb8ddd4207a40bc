"""Outputs that a ROS-default subscriber does not lose: reliable, KEEP_LAST 10, taking one sample per wake-up
like an rclpy executor and spending 1 ms in its callback, with its own types (`ros_idl`), receives every
output of windows of 20 frames (default pacing), and the frames published at shutdown (the last, partial
window), with the publish time as source timestamp."""
from __future__ import annotations

import json
import subprocess
import sys
import threading
import time

import pytest

from ros_dds_ids import domain_id

pytest.importorskip("cyclonedds")

from cyclonedds.core import Policy, Qos, ReadCondition, SampleState, ViewState, InstanceState, WaitSet  # noqa: E402
from cyclonedds.domain import Domain, DomainParticipant  # noqa: E402
from cyclonedds.sub import DataReader  # noqa: E402
from cyclonedds.topic import Topic  # noqa: E402
from cyclonedds.util import duration  # noqa: E402

from ros_idl import SMPLPersonArray, TFMessage, stamp_ns  # noqa: E402

CAMERAS = "cam0,cam1,cam2,cam3"
CALLBACK_S = 0.001  # work per message in the subscriber's callback
ROS_DEFAULT = Qos(Policy.Reliability.Reliable(duration(milliseconds=100)), Policy.History.KeepLast(10),
                  Policy.Durability.Volatile, Policy.DataRepresentation(use_cdrv0_representation=True))


class DefaultSubscriber:
    """rclpy's default subscription on /avatarpose/people and /tf: one sample taken per wake-up, decoded,
    then `CALLBACK_S` of work."""

    def __init__(self, domain: int):
        from avatarpose_ros.transports.dds_wire import LOOPBACK_XML  # the network settings the others use

        self.domain = Domain(domain, LOOPBACK_XML)
        self.dp = DomainParticipant(domain)
        self.readers = {name: DataReader(self.dp, Topic(self.dp, topic, cls), qos=ROS_DEFAULT)
                        for name, topic, cls in (("people", "rt/avatarpose/people", SMPLPersonArray),
                                                 ("tf", "rt/tf", TFMessage))}
        self.received: dict[str, list[tuple[int, int, int]]] = {n: [] for n in self.readers}  # (stamp, source, recv)
        self.waitset = WaitSet(self.dp)
        for reader in self.readers.values():
            self.waitset.attach(ReadCondition(reader, SampleState.Any | ViewState.Any | InstanceState.Any))
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while not self._stop.is_set():
            self.waitset.wait(duration(milliseconds=20))
            for name, reader in self.readers.items():
                for sample in reader.take(1):
                    if name == "people" and hasattr(sample, "header"):
                        stamp = stamp_ns(sample.header)
                    elif name == "tf" and hasattr(sample, "transforms") and sample.transforms:
                        stamp = stamp_ns(sample.transforms[0].header)
                    else:
                        continue
                    self.received[name].append((stamp, sample.sample_info.source_timestamp, time.time_ns()))
                    time.sleep(CALLBACK_S)

    def matched(self) -> bool:
        return all(len(r.get_matched_publications()) >= 1 for r in self.readers.values())

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5)


def test_a_default_depth_10_subscriber_receives_every_output_of_every_window(sample_bag, loopback_env, tmp_path):
    domain = str(domain_id(7))
    common = ["--domain", domain, "--loopback"]
    subscriber = DefaultSubscriber(int(domain))
    t_start = time.time_ns()
    # 4 passes of the 16-frame bag: 64 frames, windows of 20 frames (3 bursts of 20) and 4 left for shutdown
    refiner = subprocess.Popen([sys.executable, "-m", "avatarpose_ros.cli", "--dds", *common, "--cameras", CAMERAS,
                                "--preset", "joints", "--window", "20", "--stride", "20", "--sensor-qos", "reliable",
                                "--idle-exit", "2", "--duration", "150"],
                               env=loopback_env, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 60
        while not subscriber.matched() and time.monotonic() < deadline and refiner.poll() is None:
            time.sleep(0.05)
        assert subscriber.matched(), "the refiner's people and tf writers never matched"
        sent_log = tmp_path / "sent.jsonl"
        play = subprocess.run([sys.executable, "-m", "avatarpose_ros.tools.play_bag", str(sample_bag), *common,
                               "--wait-for", "1", "--wait", "30", "--reliable", "--loop", "4", "--log", str(sent_log)],
                              env=loopback_env, capture_output=True, text=True, timeout=120)
        assert play.returncode == 0, play.stderr
        _, log = refiner.communicate(timeout=90)
        assert refiner.returncode == 0, log
        time.sleep(0.5)
    finally:
        if refiner.poll() is None:
            refiner.kill()
        subscriber.close()
    t_end = time.time_ns()
    sent = [json.loads(line) for line in sent_log.read_text().splitlines()]
    frames = sorted({m["stamp_ns"] for m in sent if m["topic"] == "/cam0/keypoints"})
    assert len(frames) == 64
    for name in ("people", "tf"):
        stamps = [s for s, _, _ in subscriber.received[name]]
        missing = sorted(set(frames) - set(stamps))
        assert stamps == frames, f"{name}: {len(stamps)} of 64 received; missing frames {[frames.index(m) for m in missing]}"
        # the DDS source timestamp is the publish time (as rmw's), not the input frame's header stamp
        assert all(t_start <= source <= recv <= t_end for _, source, recv in subscriber.received[name])
    assert "0 windows dropped" in log
