"""The refiner as one transport-free object: messages in (from any thread), ROS messages out through a sink.

    pipeline = RefinerPipeline(config, sink)        # sink(topic, msgtype, stamp_ns, msg)
    for topic, msg in stream: pipeline.feed(topic, msg)
    pipeline.finish()                                # last window, wait for the worker

Flow: per-camera streams -> ApproximateTimeSynchronizer (sync.py) -> frames -> Windower -> Worker thread
-> assemble MultiViewFrames (decode, validate) -> stages (init [, full]) -> outputs for the new frames
-> diagnostics. Callbacks only queue messages; decoding and maths run on the worker; sets stamped at or
before the previous frame are dropped as out of order.

Cameras that come and go: live, a frame a camera is known to have skipped (it has sent a later stamp)
goes out without it; a camera silent for `camera_timeout` seconds of stamps is dropped from the
synchroniser (warned, in diagnostics) so the rest go on, and taken back in once the others' frames reach
the stamp its messages resumed at. With a bag's `timeline` (timeline.py) nothing waits: each frame is
formed over the cameras the bag holds at its stamp. A frame none of whose cameras is calibrated yet
(CameraInfo or /tf_static not there) is dropped, counted and warned with the cameras and since when, and
/diagnostics says the refiner is waiting; output starts with the first calibrated frame.
With ROS4HRI input (`keypoints_source: hri`), each camera's tracked list and body skeletons are first
gathered per image (hri_inputs.py) and enter the synchroniser as that camera's keypoints.
"""
from __future__ import annotations

import logging
import time
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from avatarpose_core.people import PeopleFrame

from .calibration_gate import CalibrationGate, CalibrationWait
from .config import RefinerConfig
from .diagnostics import waiting_status, window_status
from .errors import RefinerError
from .hri_inputs import IDS_LIST_TYPE, SKELETON_2D_TYPE, HriBodies, HriCollector
from .inputs import (CAMERA_INFO_TYPE, KEYPOINTS_TYPE, PEOPLE_TYPE, TF_TYPE, Calibration, CameraStreams,
                     FrameAssembler, camera_streams)
from .intake import Intake, ProblemLog
from .outputs import OutputPublisher, Sink
from .stages import build_stages
from .sync import ApproximateTimeSynchronizer
from .timeline import Timeline, TimelineSynchronizer, decided_sets
from .windowing import Window, Windower
from .worker import Worker

log = logging.getLogger(__name__)


@dataclass
class PersonState:
    """What the pipeline keeps about a person across windows (the refinement stage adds its avatar)."""

    track_id: int
    betas: np.ndarray
    first_stamp_ns: int
    last_stamp_ns: int
    frames: int = 0


@dataclass
class WindowTiming:
    window: int
    frames: int
    people: int
    assemble_s: float
    stages_s: dict[str, float]
    publish_s: float
    queued_s: float   # waiting for the worker
    latency_s: float  # from the moment the window's last frame was complete to its outputs being out


@dataclass
class PipelineStats:
    frames: int = 0              # synchronised frames
    published: int = 0           # frames whose outputs went out
    out_of_order: int = 0
    stopped_cameras: dict[str, int] = field(default_factory=dict)  # camera out now -> its last stamp
    camera_events: list[tuple[str, str, int]] = field(default_factory=list)  # (camera, "stopped"/"resumed", stamp)
    uncalibrated_frames: int = 0  # sets dropped because none of their cameras was calibrated yet
    windows: list[WindowTiming] = field(default_factory=list)


class RefinerPipeline:
    """The refiner over any transport.

    Args:
        config: the parameters; `config.cameras` must name the cameras (transports resolve an empty list).
        sink: receives every output message `(topic, msgtype, stamp_ns, msg)`; called from the worker thread.
        has_topic: which optional topics exist (a bag's); default all.
        threaded: work on a background thread (live) or inline in `feed` (bags, tests).
        block: when the work queue is full, wait (bags) instead of dropping the oldest window (live).
        keep_results: keep every published PeopleFrame in `results` (summaries, tests).
        timeline: a bag's instants (timeline.Timeline): frames are formed per stamp over the cameras
            present there, instead of waiting for every active camera.

    Raises:
        RefinerError: no cameras, a stage that is not available, an unreadable calibration folder.
    """

    def __init__(self, config: RefinerConfig, sink: Sink, *, has_topic=lambda topic: True, threaded: bool = True,
                 block: bool = False, keep_results: bool = False, typestore=None,
                 timeline: Timeline | None = None):
        if not config.cameras:
            raise RefinerError("no cameras configured: set `cameras` (e.g. [cam0, cam1, cam2])")
        self.config = config
        self.streams: dict[str, CameraStreams] = {c: camera_streams(config, c, has_topic=has_topic)
                                                  for c in config.cameras}
        self.stages = build_stages(config)  # an unavailable stage fails here, before any input is read
        self.calibration = (Calibration.from_folder(config.calibration, config.world_frame) if config.calibration
                            else Calibration(world_frame=config.world_frame))
        self.problems = ProblemLog()  # bad input by kind, from arrival (intake) and assembly
        self.intake = Intake(self.problems, config.world_frame, max_jump=config.max_stamp_jump)
        #: ROS4HRI body detectors' messages gathered per camera image (keypoints_source "hri"), else None
        self.hri = (HriCollector({c: st.keypoints for c, st in self.streams.items() if st.keypoints},
                                 on_new_body=self._new_body) if config.keypoints_source == "hri" else None)
        #: live transports set this to subscribe to an input topic found at run time: (topic, msgtype) -> None
        self.on_new_input = None
        self.gate = CalibrationGate(self.calibration, report_every=config.window)
        self.assembler = FrameAssembler(self.streams, self.calibration, config.people_in_topic, hri=self.hri,
                                        problems=self.problems, max_people=config.max_people)
        self.outputs = OutputPublisher(config, sink, typestore=typestore)
        self.windower = Windower(config.window, config.stride, config.offline)
        self.worker = Worker(self._process, config.work_queue, threaded=threaded)
        self.block = block
        self.stats = PipelineStats()
        self.people_state: dict[int, PersonState] = {}
        self.results: list[PeopleFrame] | None = [] if keep_results else None
        #: with keep_results, every stage's people of the published frames (init vs refined, summaries)
        self.stage_results: dict[str, list[PeopleFrame]] = {s.name: [] for s in self.stages} if keep_results else {}
        self._topic_camera = {t: c for c, st in self.streams.items() for t in st.synced}
        self._info_camera = {st.camera_info: c for c, st in self.streams.items()}
        self._active = list(config.cameras)
        self._recent: dict[str, deque] = {t: deque(maxlen=config.queue_size) for t in self._synced_topics()}
        self._camera_last: dict[str, int] = {}
        self._topic_last: dict[str, int] = {}   # input topic -> its newest stamp
        self._watermark = -1                     # every active input has sent a stamp at least this late
        self._first_stamp: int | None = None
        self._latest = -1
        self._last_frame_stamp = -1
        self._timeline = timeline
        self._resuming: dict[str, int] = {}       # stopped camera -> stamp its messages resumed at (live)
        self._present_last: dict[str, int] = {}   # camera -> stamp of the last frame it was in
        self._sync = self._make_sync()
        self._warm_up(typestore)
        self.last_published = None  # (MultiViewFrame, PeopleFrame) of the newest frame out, for pictures

    def _warm_up(self, typestore) -> None:
        """rosbags generates each type's (de)serialiser on first use (~5-20 ms a type): do it now, not in
        the first window's latency."""
        from avatarpose_core.rosmsg import get_typestore
        from avatarpose_core.rosmsg.defaults import new_message
        store = typestore or get_typestore()
        for msgtype in {*self.subscriptions().values(), *(t.msgtype for t in self.outputs.topics.values()),
                        *([SKELETON_2D_TYPE] if self.hri else [])}:
            store.deserialize_cdr(store.serialize_cdr(new_message(store, msgtype), msgtype), msgtype)

    # -- what to subscribe to -----------------------------------------------------------------------
    def subscriptions(self) -> dict[str, str]:
        """Topic -> message type of every input (synchronised streams, camera_info, /tf_static, people)."""
        subs = {"/tf_static": TF_TYPE} if not self.config.calibration else {}
        for st in self.streams.values():
            if st.keypoints:
                subs[st.keypoints] = IDS_LIST_TYPE if self.hri else KEYPOINTS_TYPE
            for topic in (st.image, st.mask):
                if topic:
                    subs[topic] = st.image_type if topic == st.image else "sensor_msgs/msg/Image"
            if not self.config.calibration:
                subs[st.camera_info] = CAMERA_INFO_TYPE
        if self.config.people_in_topic:
            subs[self.config.people_in_topic] = PEOPLE_TYPE
        return subs

    def _new_body(self, topic: str) -> None:
        if self.on_new_input is not None:
            self.on_new_input(topic, SKELETON_2D_TYPE)

    def input_topics(self, available) -> list[str]:
        """The topics among `available` (a bag's) this pipeline reads: `subscriptions()` and, with ROS4HRI
        input, every body's Skeleton2D topic (their names carry the body ids, so they are not known before)."""
        subs = self.subscriptions()
        extra = self.hri.skeleton_topics(available) if self.hri else []
        return [t for t in available if t in subs] + extra

    def _synced_topics(self, cameras: list[str] | None = None) -> list[str]:
        topics = [t for c in (cameras if cameras is not None else self.config.cameras) for t in self.streams[c].synced]
        return topics + ([self.config.people_in_topic] if self.config.people_in_topic else [])

    def _make_sync(self) -> ApproximateTimeSynchronizer | TimelineSynchronizer:
        if self._timeline is not None:
            return TimelineSynchronizer(self._timeline, max_pending=max(64, self.config.queue_size))
        return ApproximateTimeSynchronizer(self._synced_topics(self._active), self.config.queue_size, self.config.slop)

    @property
    def active_cameras(self) -> list[str]:
        return list(self._active)

    # -- input ---------------------------------------------------------------------------------------
    def feed_cdr(self, topic: str, msgtype: str, raw, typestore=None) -> None:
        """Hand over one message as the CDR bytes a transport received: decoded (with `typestore`, default
        ours), then fed; bytes that do not decode are counted per topic and skipped."""
        msg = self.intake.decode(topic, msgtype, raw, typestore)
        if msg is not None:
            self.feed(topic, msg)

    def feed(self, topic: str, msg) -> None:
        """Hand over one message (one thread at a time, cheap): calibration is stored, streams are
        synchronised; what cannot be used is counted and skipped (intake.py)."""
        if topic == "/tf_static":
            if self.intake.tf_static(msg, self.calibration.tf_static):
                self.calibration.add_tf_static(msg)
            return
        if topic in self._info_camera:
            if self.intake.camera_info(self._info_camera[topic], topic, msg, self.calibration.tf_static):
                self.calibration.add_camera_info(self._info_camera[topic], msg)
            return
        if self.hri is not None and not isinstance(msg, HriBodies) and self.hri.handles(topic):
            for tracked_topic, bodies in self.hri.feed(topic, msg):  # an image's bodies, once all are in
                self.feed(tracked_topic, bodies)
            return
        camera = self._topic_camera.get(topic)
        if camera is None and topic != self.config.people_in_topic:
            log.debug("ignoring a message on %s (not an input)", topic)
            return
        voters = self._active + ([self.config.people_in_topic] if self.config.people_in_topic else [])
        stamp = self.intake.stamp(topic, getattr(msg, "header", None), camera or topic, self._latest, voters)
        if stamp is None:
            return
        for voter, seen in self.intake.followed.items():  # the whole rig jumped: none of it is silent
            self._camera_last[voter] = max(seen, self._camera_last.get(voter, -1))
        if camera is not None:
            self._camera_last[camera] = max(stamp, self._camera_last.get(camera, -1))
            if camera not in self._active and self._timeline is None:  # stopped: kept aside until re-admitted
                self._recent[topic].append((stamp, msg))
                if stamp > self.stats.stopped_cameras.get(camera, stamp):
                    self._resuming.setdefault(camera, stamp)
                return
        self._recent[topic].append((stamp, msg))
        self._topic_last[topic] = max(stamp, self._topic_last.get(topic, -1))
        self._first_stamp = stamp if self._first_stamp is None else self._first_stamp
        resynced = False
        if stamp > self._latest:
            self._latest = stamp
            if self._timeline is None:
                resynced = self._check_cameras()
        if self._timeline is None and (self._fill_gaps() or resynced):
            return  # this message was offered to the new synchroniser with the rest
        for set_stamp, members in self._sync.add(topic, stamp, msg):
            self._on_set(set_stamp, members)

    def _check_cameras(self, timeout_s: float | None = None) -> bool:
        """Drop the cameras silent for the timeout; returns whether any was (the synchroniser is new)."""
        timeout = int((self.config.camera_timeout if timeout_s is None else timeout_s) * 1e9)
        stopped = [c for c in self._active if self._latest - self._camera_last.get(c, self._first_stamp) > timeout]
        if not stopped or len(stopped) == len(self._active):
            return False
        for camera in stopped:
            last = self._camera_last.get(camera)
            self.stats.stopped_cameras[camera] = -1 if last is None else last
            self.stats.camera_events.append((camera, "stopped", self.stats.stopped_cameras[camera]))
            self._active.remove(camera)
            self._resuming.pop(camera, None)
        log.warning("camera(s) %s: no messages for more than %.2f s of stamps (last at %s); continuing on %s",
                    ", ".join(stopped), self.config.camera_timeout,
                    ", ".join(str(self.stats.stopped_cameras[c]) for c in stopped), ", ".join(self._active))
        self._resync()
        return True

    def _resync(self) -> None:
        """A new synchroniser over the active cameras, offered the messages not yet in a frame."""
        self._sync = self._make_sync()
        keep = set(self._synced_topics(self._active))
        pending = sorted(((s, t, m) for t in keep for s, m in self._recent[t] if s > self._last_frame_stamp),
                         key=lambda item: item[:2])
        for stamp, topic, msg in pending:
            for set_stamp, members in self._sync.add(topic, stamp, msg):
                self._on_set(set_stamp, members)

    def _fill_gaps(self) -> bool:
        """Live: every input's messages come in stamp order, so once each has sent a stamp past an instant,
        that instant's set is final; one missing a camera (silent, not yet timed out) or an image (lost,
        best effort) goes out without it instead of waiting in vain. Returns whether any did."""
        if self.config.people_in_topic:
            return False
        topics = self._synced_topics(self._active)
        watermark = min(self._topic_last.get(t, -1) for t in topics)
        if watermark <= self._watermark:
            return False  # no input moved past anything new (the usual case: cheap)
        self._watermark = watermark
        sets = decided_sets(self._recent, {c: self.streams[c].synced for c in self._active},
                            self._last_frame_stamp, watermark, self.config.slop)
        for set_stamp, members in sets:
            self._on_set(set_stamp, members)
        if sets:
            self._resync()
        return bool(sets)

    def _readmit(self, stamp: int, members: dict) -> list[str]:
        """Take back the stopped cameras whose messages resumed by the frame at `stamp` (the others' frames
        have caught up with them); their messages of that stamp join its set. Returns them."""
        slop = int(self.config.slop * 1e9)
        back = [c for c, since in self._resuming.items() if since < stamp + slop]
        for camera in back:
            since = self._resuming.pop(camera)
            last = self.stats.stopped_cameras.pop(camera, -1)
            self.stats.camera_events.append((camera, "resumed", since))
            log.warning("camera %s: messages again from stamp %d ns (silent since %d ns); taken back in", camera,
                        since, last)
            for topic in self.streams[camera].synced:
                near = [(abs(s - stamp), m) for s, m in self._recent[topic] if abs(s - stamp) < slop]
                if near:
                    members[topic] = min(near, key=lambda item: item[0])[1]
        if back:
            self._active = [c for c in self.config.cameras if c in self._active or c in back]
        return back

    def _frame_cameras(self, members: dict) -> list[str]:
        if not any(t in self._topic_camera for t in members):  # upstream people only: every camera's view
            return list(self.config.cameras)
        return [c for c in self.config.cameras if any(t in members for t in self.streams[c].synced)]

    def _note_presence(self, stamp: int, cameras: list[str]) -> None:
        """Timeline: a camera missing from a frame after being in the previous one stopped; back, resumed."""
        for camera in self._active:
            if camera not in cameras:
                last = self._present_last.get(camera, -1)
                self.stats.stopped_cameras[camera] = last
                self.stats.camera_events.append((camera, "stopped", last))
                log.warning("camera %s: not in the bag from the frame stamped %d ns on (last in %d ns); frames "
                            "go on with %s", camera, stamp, last, ", ".join(cameras))
        for camera in cameras:
            if camera in self.stats.stopped_cameras:
                self.stats.stopped_cameras.pop(camera)
                self.stats.camera_events.append((camera, "resumed", stamp))
                log.warning("camera %s: back in the bag from the frame stamped %d ns", camera, stamp)
            self._present_last[camera] = stamp
        self._active = list(cameras)

    def _on_set(self, stamp: int, members: dict) -> None:
        if stamp <= self._last_frame_stamp:
            self.stats.out_of_order += 1
            log.warning("frame stamped %d ns is not after the previous frame (%d ns): dropped as out of order "
                        "(%d so far)", stamp, self._last_frame_stamp, self.stats.out_of_order)
            return
        back = self._readmit(stamp, members) if self._resuming else []
        cameras = self._frame_cameras(members)
        self._last_frame_stamp = stamp
        admitted, wait = self.gate.admit(stamp, cameras)
        self.stats.uncalibrated_frames = self.gate.dropped
        if wait is not None:
            self.worker.submit(wait, block=self.block)
        if admitted:
            if self._timeline is not None:
                self._note_presence(stamp, cameras)
            index = self.stats.frames
            self.stats.frames += 1
            window = self.windower.add((index, stamp, members))
            if window is not None:
                self._submit(window)
        if back:  # the synchroniser waits for them again from the next frame on
            self._resync()

    def _submit(self, window: Window) -> None:
        window.completed_at = time.perf_counter()
        self.worker.submit(window, block=self.block)

    def finish(self, timeout: float | None = None) -> None:
        """End of stream: cameras that fell silent before the others are dropped (their partners' frames
        still go out), the frames still buffered are processed, and every output is out."""
        for tracked_topic, bodies in self.hri.flush() if self.hri is not None else []:
            self.feed(tracked_topic, bodies)  # the last images of ROS4HRI input, with the bodies that came
        if self._timeline is not None:
            for set_stamp, members in self._sync.flush():
                self._on_set(set_stamp, members)
        elif self._latest >= 0:
            self._check_cameras(timeout_s=self.config.slop)
        window = self.windower.flush()
        if window is not None:
            self._submit(window)
        self.worker.join(timeout)

    def close(self) -> None:
        self.worker.close()

    # -- work (worker thread) -------------------------------------------------------------------------
    def _process(self, window: Window | CalibrationWait) -> None:
        if isinstance(window, CalibrationWait):
            self.outputs.publish_diagnostics(window.stamp_ns, *waiting_status(window, dict(self.gate.since), self.stats))
            return
        t0 = time.perf_counter()
        assembled = [self.assembler.assemble(i, s, m) for i, s, m in window.frames]
        frames = [f for f, _ in assembled]
        people = None
        if self.config.people_in_topic:
            people = [p if p is not None else PeopleFrame(f.index, f.stamp_ns, []) for f, p in assembled]
        t1 = time.perf_counter()
        stage_s = {}
        for stage in self.stages:
            ts = time.perf_counter()
            people = stage.run(frames, people)
            stage_s[stage.name] = time.perf_counter() - ts
            if len(people) != len(frames):
                raise RefinerError(f"stage {stage.name} returned {len(people)} frames for a window of {len(frames)}")
            if stage.name in self.stage_results:
                self.stage_results[stage.name].extend(
                    PeopleFrame(p.index, f.stamp_ns, p.people) for f, p in list(zip(frames, people))[window.publish_from:])
        t2 = time.perf_counter()
        self.outputs.begin_window([f.stamp_ns for f in frames[window.publish_from:]])
        for frame, result in list(zip(frames, people))[window.publish_from:]:
            self.outputs.publish_frame(frame, result)
            self._remember(result, frame.stamp_ns)
            self.last_published = (frame, result)
        self.stats.published += window.new_frames
        t3 = time.perf_counter()
        count = sum(len(p.people) for p in people[window.publish_from:])
        timing = WindowTiming(window.number, len(frames), count, t1 - t0, stage_s, t3 - t2,
                              t0 - (window.completed_at or t0), t3 - (window.completed_at or t0))
        self.stats.windows.append(timing)
        self._diagnostics(window, frames, timing)

    def _remember(self, result: PeopleFrame, stamp: int) -> None:
        if self.results is not None:
            self.results.append(PeopleFrame(result.index, stamp, result.people))
        for person in result.people:
            state = self.people_state.get(person.track_id)
            if state is None:
                state = self.people_state[person.track_id] = PersonState(person.track_id, person.betas, stamp, stamp)
            state.betas, state.last_stamp_ns = np.asarray(person.betas), stamp
            state.frames += 1

    def _diagnostics(self, window: Window, frames: list, timing: WindowTiming) -> None:
        level, message, values = window_status(self.config.cameras, window, frames, timing, self.stats,
                                                dict(self.assembler.problems), dict(self.gate.since),
                                                self.worker.dropped, self._sync.stats.evicted)
        values["bad_input"] = self.problems.total()
        self.outputs.publish_diagnostics(frames[-1].stamp_ns, level, message, values)
