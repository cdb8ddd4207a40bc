"""Bag transport: replay a rosbag2 bag (MCAP or sqlite3) through the pipeline into a new MCAP bag.

Every synchronised frame of the input is processed (the worker waits rather than drop: a bag is not
live). The output bag is written as the run goes; Ctrl-C, a crash or a damaged input leave it valid and
readable with every frame finished so far. An existing output is never overwritten.
"""
from __future__ import annotations

import logging
import re
import time
from signal import SIGINT
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
from tqdm import tqdm

from avatarpose_core.people import PeopleFrame
from avatarpose_core.rosmsg import BagError, BagReader, BagWriter, RosMsgError, get_typestore, people_from_msg
from avatarpose_core.rosmsg.qos import qos_name_of

from ..config import RefinerConfig
from ..errors import InputUnusableError, RefinerError
from ..exits import ExitStatus, signal_of, status_of_signal
from ..evaluation import GroundTruthScore, mean_shared_volume, score_against_ground_truth
from ..overlay import draw_people, side_by_side
from ..inputs import camera_streams
from ..pipeline import RefinerPipeline
from ..timeline import Timeline

log = logging.getLogger(__name__)
GROUND_TRUTH_TOPIC = "/groundtruth/people"


@dataclass
class BagRun:
    """What a bag run did (the CLI prints it as the summary)."""

    input: Path
    output: Path
    picture: Path | None
    config: RefinerConfig
    cameras: list[str]
    frames: int = 0
    published: int = 0
    people: int = 0
    tracks: int = 0
    seconds: float = 0.0
    startup_s: float = 0.0
    interrupted: bool = False
    signal: int | None = None           # the signal that interrupted the run (SIGINT, SIGTERM)
    error: str | None = None
    input_damage: str | None = None
    warnings: list[str] = field(default_factory=list)
    lost: list[str] = field(default_factory=list)   # what of the input was lost: storage, messages, topics
    lost_messages: int = 0              # input messages recorded in the bag but not read, decoded or used
    lost_by_topic: dict[str, int] = field(default_factory=dict)  # of those, the unread or undecodable ones
    scores: dict[str, GroundTruthScore | None] = field(default_factory=dict)
    results: list[PeopleFrame] = field(default_factory=list)
    penetration: dict = field(default_factory=dict)   # stage -> mean cm^3 shared by different people (or None)
    pipeline: RefinerPipeline | None = None

    @property
    def exit_status(self) -> ExitStatus:
        """What the run's exit says (avatarpose_ros.exits): a signal, a crash, nothing usable, losses, or clean."""
        if self.interrupted:
            return status_of_signal(self.signal if self.signal is not None else SIGINT)
        if self.error:
            return ExitStatus.ERROR
        if self.frames == 0:
            return ExitStatus.NOTHING_USABLE
        return ExitStatus.SALVAGED if self.lost else ExitStatus.OK


def picture_path(out: Path) -> Path:
    """Where the summary picture of output bag `out` goes: next to it, `<out>.png`."""
    return out.parent / f"{out.name}.png"


def discover_cameras(topics: dict[str, object], config: RefinerConfig) -> list[str]:
    """Camera namespaces of a bag: every `/<ns>/<keypoints_topic>` or `/<ns>/<camera_info_topic>`."""
    found = set()
    for suffix in (config.keypoints_topic, config.camera_info_topic):
        pattern = re.compile(rf"^/([^/]+)/{re.escape(suffix.strip('/'))}$")
        found.update(m.group(1) for t in topics if (m := pattern.match(t)))
    return sorted(found, key=lambda c: (len(c), c))


def usable_cameras(topics: dict[str, object], config: RefinerConfig, warnings: list[str]) -> list[str]:
    """The configured (or discovered) cameras whose required topics the bag has; the others are named."""
    wanted = config.cameras or discover_cameras(topics, config)
    usable = []
    for camera in wanted:
        required = [] if config.people_in_topic else [config.topic(camera, config.keypoints_topic)]
        if not config.calibration:
            required.append(config.topic(camera, config.camera_info_topic))
        if missing := [t for t in required if t not in topics]:
            warnings.append(f"camera {camera}: topic {', '.join(missing)} not in the bag; camera {camera} left out")
            log.warning(warnings[-1])
            continue
        usable.append(camera)
    if not usable:
        raise InputUnusableError(f"no usable camera in the bag (wanted {', '.join(wanted) or 'any /<cam>/keypoints'});"
                                 f" it has topics {', '.join(sorted(topics))}")
    if len(usable) < 2 and not config.people_in_topic:
        warnings.append(f"only one usable camera ({usable[0]}): people cannot be triangulated from a single view, "
                        "so none will be found")
        log.warning(warnings[-1])
    if not config.calibration and "/tf_static" not in topics:
        raise InputUnusableError("the bag has no /tf_static (camera poses); give a calibration folder (--calibration)")
    if config.people_in_topic and config.people_in_topic not in topics:
        raise InputUnusableError(f"topic {config.people_in_topic} (people_in_topic) is not in the bag")
    return usable


def run_bag(bag_in: str | Path, bag_out: str | Path, config: RefinerConfig, *, copy_inputs: bool = False,
            progress: bool = True) -> BagRun:
    """Run the refiner over every frame of `bag_in`, writing the outputs (and the inputs, if asked) to `bag_out`.

    Raises:
        RefinerError: `bag_in` does not exist, `bag_out` (or its picture) exists, a stage is unavailable.
        InputUnusableError: `bag_in` is not a readable bag, or has no usable camera or calibration.
        KeyboardInterrupt is caught: the run ends with `interrupted` set and a valid output bag.
    """
    start = time.perf_counter()
    bag_in, bag_out = Path(bag_in), Path(bag_out)
    picture = picture_path(bag_out)
    for target in (bag_out, picture):
        if target.exists():
            raise RefinerError(f"{target} exists already; not overwriting it")
    if not bag_in.exists():
        raise RefinerError(f"input bag {bag_in} does not exist")
    try:
        reader = BagReader(bag_in).open()
    except BagError as exc:
        raise InputUnusableError(str(exc)) from exc
    store = get_typestore()
    try:
        topics = reader.topics
        run = BagRun(bag_in, bag_out, None, config, [], input_damage=reader.damage)
        if reader.damage:
            run.warnings.append(f"input bag damaged: {reader.damage}")
        wanted_cameras, known_warnings = config.cameras or discover_cameras(topics, config), len(run.warnings)
        run.cameras = usable_cameras(topics, config, run.warnings)
        left_out = {c: w for c in wanted_cameras if c not in run.cameras
                    for w in run.warnings[known_warnings:] if w.startswith(f"camera {c}:")}
        config = config.replace(cameras=run.cameras)
        run.config = config
        writer = BagWriter(bag_out, typestore=store)
        # Built first, so a stage that is not available fails before any output exists.
        pipeline = RefinerPipeline(config, lambda topic, _type, stamp, msg: writer.write(topic, stamp, msg),
                                   has_topic=lambda t: t in topics, threaded=False, block=True, keep_results=True,
                                   typestore=store, timeline=read_timeline(reader, config, topics))
        run.pipeline = pipeline
        with writer:
            from ..topics import output_topics
            for out in output_topics(config).values():
                writer.add_topic(out.topic, out.msgtype, qos=out.qos)
            inputs = pipeline.input_topics(topics)
            copied = _add_copied_topics(writer, topics, store) if copy_inputs else set()
            wanted = sorted(set(inputs) | copied | ({GROUND_TRUTH_TOPIC} & set(topics)))
            truth: dict[int, PeopleFrame] = {}
            run.startup_s = time.perf_counter() - start
            frames_total = _expected_frames(topics, pipeline)
            last_stamp, read_error = 0, None
            with tqdm(total=frames_total, unit="frame", desc="refiner", disable=not progress) as bar:
                try:
                    for topic, _, stamp, msg in reader.messages(wanted, skip_undecodable=True):
                        last_stamp = max(last_stamp, stamp)
                        if topic in copied:
                            writer.write(topic, stamp, msg)
                        if topic == GROUND_TRUTH_TOPIC:
                            _add_truth(truth, msg, run)
                        elif topic in inputs:
                            pipeline.feed(topic, msg)
                            bar.update(pipeline.stats.frames - bar.n)
                    pipeline.finish()
                except (BagError, RosMsgError) as exc:  # damage past the last good message: the rest is lost
                    read_error = f"{exc}; the rest of the bag was not read, every frame before it was kept"
                    log.error(read_error)
                    pipeline.finish()  # what was read before the damage is still processed
                except Exception as exc:  # a crash mid-run: stop, keep the bag valid with what is finished
                    run.error = f"{type(exc).__name__}: {exc}; stopped after {pipeline.stats.published} frames"
                    log.exception("refiner failed on %s", bag_in)
                except KeyboardInterrupt as exc:
                    run.interrupted, run.signal = True, signal_of(exc)
                    log.warning("interrupted: closing %s with the %d frames finished", bag_out,
                                pipeline.stats.published)
                bar.update(pipeline.stats.frames - bar.n)
            run.results = pipeline.results or []
            _fill_counts(run, pipeline)
            brief = _note_losses(run, reader, pipeline, left_out, read_error)
            _publish_run_status(run, pipeline, last_stamp, brief)
        body_model = None   # loaded once, only where some stage fitted SMPL people
        for stage, frames in (pipeline.stage_results or {config.stage: run.results}).items():
            run.scores[stage] = score_against_ground_truth(frames, truth, int(config.slop * 1e9))
            if body_model is None and any(np.any(p.body_pose) for f in frames for p in f.people):
                from avatarpose_core.body import load_body_model
                body_model = load_body_model(config.body_model or None)
            run.penetration[stage] = mean_shared_volume(frames, body_model) if body_model is not None else None
        run.picture = write_picture(picture, pipeline)
        for key, count in pipeline.assembler.problems.items():
            run.warnings.append(f"{pipeline.assembler.problem_text[key]} ({count} frames)")
        for camera, event, stamp in pipeline.stats.camera_events:
            if event == "resumed":
                run.warnings.append(f"camera {camera} back from stamp {stamp} ns; its frames use it again")
        for camera, last in pipeline.stats.stopped_cameras.items():
            run.warnings.append(f"camera {camera} stopped (last stamp {last} ns); continued on "
                                f"{', '.join(pipeline.active_cameras)}")
        if pipeline.stats.uncalibrated_frames:
            run.warnings.append(f"{pipeline.stats.uncalibrated_frames} frames dropped: none of their cameras was "
                                f"calibrated ({pipeline.gate.describe(list(pipeline.gate.since)) or 'calibrated later'})")
        if pipeline.stats.out_of_order:
            run.warnings.append(f"{pipeline.stats.out_of_order} frames out of stamp order dropped")
    finally:
        reader.close()
    run.seconds = time.perf_counter() - start
    return run


def read_timeline(reader: BagReader, config: RefinerConfig, topics) -> Timeline:
    """The bag's instants over the synchronised topics (header stamps, payloads not decoded): frames are
    then formed per stamp over the cameras the bag holds there. A damaged bag gives the instants before
    the damage (the replay stops there too)."""
    synced = [t for c in config.cameras for t in camera_streams(config, c, has_topic=lambda t: t in topics).synced]
    synced += [config.people_in_topic] if config.people_in_topic else []
    stamps = []
    try:
        stamps.extend(reader.header_stamps([t for t in synced if t in topics]))
    except BagError as exc:
        log.warning("timeline: %s; it ends there (as the replay will)", exc)
    return Timeline.from_stamps(stamps, config.slop)


def _expected_frames(topics, pipeline: RefinerPipeline) -> int | None:
    counts = [topics[t].count for st in pipeline.streams.values() for t in st.synced[:1] if t in topics]
    return max(counts) if counts else None


def _add_copied_topics(writer: BagWriter, topics, store) -> set[str]:
    copied = set()
    for name, info in topics.items():
        if name in writer.topics:
            log.warning("not copying input topic %s: the refiner writes that topic", name)
            continue
        if info.msgtype not in store.types:
            log.warning("not copying input topic %s: type %s is unknown here", name, info.msgtype)
            continue
        qos = next((q for q in (qos_name_of(p) for p in info.qos) if q), None)
        writer.add_topic(name, info.msgtype, qos=qos)
        copied.add(name)
    return copied


def _add_truth(truth: dict[int, PeopleFrame], msg, run: BagRun) -> None:
    try:
        frame = people_from_msg(msg, len(truth), topic=GROUND_TRUTH_TOPIC)
    except RosMsgError as exc:
        run.warnings.append(str(exc))
        run.lost.append(str(exc))
        run.lost_messages += 1
        return
    truth[frame.stamp_ns] = frame


def _note_losses(run: BagRun, reader: BagReader, pipeline: RefinerPipeline, left_out: dict[str, str],
                 read_error: str | None) -> list[str]:
    """Name in `run.lost` what of the input was not used: damaged storage, unread, undecodable or dropped
    messages, cameras whose topics are missing (`left_out`: camera -> its warning). A run that lost
    anything exits with status 3.

    Returns the same, briefly ("topic: what xN"), for the final /diagnostics message."""
    brief = [f"{GROUND_TRUTH_TOPIC}: undecodable x{len(run.lost)}"] if run.lost else []  # _add_truth's
    if read_error:
        run.lost.append(read_error)
        brief.append("input unreadable past the last good message")
    if reader.damage:
        run.input_damage = reader.damage
        run.lost.insert(0, f"input bag damaged: {reader.damage}")
        brief.insert(0, "input bag damaged")
    run.lost.extend(reader.losses.describe())
    run.lost_messages += reader.losses.total
    run.lost_by_topic = reader.losses.by_topic
    brief.extend(f"{topic}: lost x{count}" for topic, count in run.lost_by_topic.items())
    run.lost.extend(left_out.values())
    brief.extend(f"camera {camera} left out" for camera in left_out)
    for key, count in pipeline.assembler.problems.items():
        run.lost.append(f"{pipeline.assembler.problem_text[key]} ({count} frames)")
        run.lost_messages += count
        brief.append(f"{key} x{count}")
    if pipeline.stats.out_of_order:
        run.lost.append(f"{pipeline.stats.out_of_order} frames out of stamp order dropped")
        run.lost_messages += pipeline.stats.out_of_order
        brief.append(f"{pipeline.stats.out_of_order} frames out of order")
    return brief


def _publish_run_status(run: BagRun, pipeline: RefinerPipeline, stamp_ns: int, brief: list[str]) -> None:
    """The last /diagnostics of the output bag: the run's exit status and what was lost, for tools reading it."""
    status = run.exit_status
    level = 0 if status == ExitStatus.OK else 1 if status in (ExitStatus.SALVAGED, ExitStatus.SIGINT,
                                                               ExitStatus.SIGTERM) else 2
    message = {ExitStatus.OK: "run complete", ExitStatus.SALVAGED: "input salvaged: " + "; ".join(brief),
               ExitStatus.NOTHING_USABLE: "nothing usable in the input: no frame assembled",
               ExitStatus.ERROR: f"run failed: {run.error}"}.get(status, "run interrupted")
    values = {"exit_status": int(status), "status": status.name.lower(), "frames": run.frames,
              "published": run.published, "lost_messages": run.lost_messages,
              **{f"lost {i + 1}": text for i, text in enumerate(run.lost)}}
    pipeline.outputs.publish_diagnostics(stamp_ns, level, message, values)


def _fill_counts(run: BagRun, pipeline: RefinerPipeline) -> None:
    run.frames, run.published = pipeline.stats.frames, pipeline.stats.published
    run.people = sum(len(f.people) for f in run.results)
    run.tracks = len(pipeline.people_state)


def write_picture(path: Path, pipeline: RefinerPipeline) -> Path | None:
    """Skeletons of the newest frame over (up to) two camera images, as a PNG at `path` (atomically)."""
    if pipeline.last_published is None:
        return None
    frame, people = pipeline.last_published
    views = [v for v in frame.views.values() if v.image is not None][:2]
    if not views:
        return None
    picture = side_by_side([draw_people(v.image, v.camera, people) for v in views])
    ok, data = cv2.imencode(".png", cv2.cvtColor(picture, cv2.COLOR_RGB2BGR))
    if not ok:
        return None
    tmp = path.parent / f".{path.name}.partial"
    tmp.write_bytes(data.tobytes())
    tmp.rename(path)
    return path
