"""Checks on each message as it arrives, before it reaches the calibration or the synchroniser.

What a transport hands over may be anything: bytes that do not decode, stamps that are invalid or leap
ahead, a /tf_static that is not finite or contradicts the transforms already known, a CameraInfo whose
intrinsics can never make a camera or whose frame no transform reaches. Each is refused here, counted per
kind and warned about once (`ProblemLog`, shared with the FrameAssembler, so the counts appear in
/diagnostics and in a bag run's summary); every other message goes on as if the bad one had not come.

A stamp more than `max_jump` seconds ahead of the newest accepted one is refused unless every active
camera (voter) has sent one that far ahead, within `max_jump` of each other: a whole rig whose clock
jumped is followed after one frame, while one stray stamp can neither drop the other cameras as silent nor
poison the synchroniser.
"""
from __future__ import annotations

import logging
import threading
from collections import Counter

import numpy as np

from avatarpose_core.rosmsg import RosMsgError, StaticTransforms, check_camera_info, decode_cdr

log = logging.getLogger(__name__)


class ProblemLog:
    """Bad input by kind ("topic: what"): counted, and warned about once per kind. Thread-safe."""

    def __init__(self) -> None:
        self.counts: Counter[str] = Counter()  # kind -> occurrences
        self.text: dict[str, str] = {}         # kind -> the message of its first occurrence
        self._lock = threading.Lock()

    def report(self, kind: str, text: str) -> None:
        with self._lock:
            first = kind not in self.counts
            if first:
                self.text[kind] = text
            self.counts[kind] += 1
        if first:
            log.warning("%s (shown once; later occurrences are counted in /diagnostics)", text)

    def total(self) -> int:
        return sum(self.counts.values())


class Intake:
    """Decide, message by message, what the pipeline may use (see the module docstring).

    Args:
        problems: where refusals are counted.
        world_frame: the frame camera poses are resolved to.
        max_jump: seconds a stamp may lie ahead of the newest accepted one.
    """

    def __init__(self, problems: ProblemLog, world_frame: str = "world", max_jump: float = 10.0):
        self.problems = problems
        self.world_frame = world_frame
        self.max_jump_ns = int(max_jump * 1e9)
        self._ahead: dict[str, int] = {}  # voter -> its newest refused stamp beyond the jump
        #: after a jump every voter agreed on: voter -> its stamp there (the pipeline marks them all alive)
        self.followed: dict[str, int] = {}

    def decode(self, topic: str, msgtype: str, raw, typestore=None):
        """The message in `raw` (CDR bytes), or None (counted) where it does not decode."""
        try:
            return decode_cdr(raw, msgtype, topic=topic, typestore=typestore)
        except RosMsgError as exc:
            self.problems.report(f"{topic}: undecodable", f"{exc}; message skipped")
            return None

    def stamp(self, topic: str, header, voter: str, latest: int, voters: list[str]) -> int | None:
        """The header's stamp in ns, or None (counted) where it is invalid or an unconfirmed leap ahead."""
        self.followed = {}
        try:
            sec, nanosec = int(header.stamp.sec), int(header.stamp.nanosec)
        except (AttributeError, TypeError, ValueError):
            self.problems.report(f"{topic}: bad stamp", f"topic {topic}: message without a usable header stamp; skipped")
            return None
        if sec < 0 or not 0 <= nanosec < 1_000_000_000:
            self.problems.report(f"{topic}: bad stamp", f"topic {topic}: invalid stamp sec={sec} nanosec={nanosec}; "
                                 "message skipped")
            return None
        stamp = sec * 1_000_000_000 + nanosec
        if latest < 0 or stamp <= latest + self.max_jump_ns:
            self._ahead.pop(voter, None)
            return stamp
        self._ahead[voter] = stamp
        ahead = [self._ahead[v] for v in voters if v in self._ahead]
        if len(ahead) == len(voters) and max(ahead) - min(ahead) <= self.max_jump_ns:
            self.followed = {v: self._ahead[v] for v in voters}
            self._ahead.clear()
            log.warning("every camera's stamps jumped %.3f s ahead: following them", (stamp - latest) / 1e9)
            return stamp
        self.problems.report(f"{topic}: stamp jump", f"topic {topic}: stamp {stamp} ns is {(stamp - latest) / 1e9:.3f} s "
                             f"ahead of the newest accepted ({latest} ns) while the other cameras are not; skipped")
        return None

    def tf_static(self, msg, known: list) -> bool:
        """Whether a /tf_static message adds transforms that are finite and agree with the `known` messages
        (a frame with a second parent, a cycle, or a changed transform is refused; a repeat adds nothing)."""
        try:
            before = StaticTransforms(known, self.world_frame)
            after = StaticTransforms([*known, msg], self.world_frame)
        except RosMsgError as exc:
            self.problems.report("/tf_static: bad", f"{exc}; that /tf_static message is not used")
            return False
        new, known_links, links = False, before.links, after.links
        for child, (parent, matrix) in links.items():
            old = known_links.get(child)
            if old is None:
                new = True
            elif not np.allclose(old[1], matrix, rtol=0, atol=1e-9):
                self.problems.report("/tf_static: changed", f"/tf_static: transform {parent!r} -> {child!r} differs "
                                     "from the one already in use; the first is kept")
                return False
        for child in links:
            chain = [child]
            while chain[-1] in links:
                parent = links[chain[-1]][0]
                if parent in chain:
                    self.problems.report("/tf_static: bad", f"/tf_static: cycle {' <- '.join([*chain, parent])}; "
                                         "that /tf_static message is not used")
                    return False
                chain.append(parent)
        return new

    def camera_info(self, camera: str, topic: str, msg, known_tf: list) -> bool:
        """Whether a CameraInfo can make a camera: usable intrinsics, and (once /tf_static is known) a frame
        that some transform connects to the world."""
        try:
            check_camera_info(msg, camera)
        except RosMsgError as exc:
            self.problems.report(f"{topic}: bad", f"topic {topic}: {exc}; that CameraInfo is not used")
            return False
        if known_tf:
            try:
                StaticTransforms(known_tf, self.world_frame).world_T(msg.header.frame_id)
            except RosMsgError as exc:
                self.problems.report(f"{topic}: unreachable frame", f"topic {topic}: {exc}; that CameraInfo is not used")
                return False
        return True
