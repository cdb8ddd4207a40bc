"""BVH motion-capture files: parser and forward kinematics.

A BVH file has a HIERARCHY (joints with rest offsets and their channel lists, End Sites) and a MOTION
block (one line of channel values per frame). Rotation channels of a joint compose in the order they are
listed (``Zrotation Yrotation Xrotation`` means ``R = Rz @ Ry @ Rx``, degrees); position channels add to
the joint's rest offset. Both CRLF and LF line endings are read. Malformed input raises `BVHError`
naming the file and line.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

log = logging.getLogger(__name__)

_CHANNELS = ("Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation", "Zrotation")


class BVHError(ValueError):
    """A BVH file that cannot be read; the message names the file and line."""


@dataclass(frozen=True)
class BVHSkeleton:
    """The joint tree of a BVH file, in file order (a parent always precedes its children).

    Attributes:
        names: joint names (J,).
        parents: parent index per joint, -1 for the root (J,).
        offsets: rest offset of each joint from its parent, BVH units (J, 3).
        channels: channel names per joint, in file order.
        end_sites: rest offset of the End Site below each joint, or None (J,).
    """

    names: tuple[str, ...]
    parents: np.ndarray
    offsets: np.ndarray
    channels: tuple[tuple[str, ...], ...]
    end_sites: tuple[np.ndarray | None, ...]

    @property
    def num_joints(self) -> int:
        return len(self.names)

    @property
    def num_channels(self) -> int:
        return sum(len(c) for c in self.channels)

    def index(self, name: str) -> int:
        """Index of the joint called `name` (KeyError naming it if absent)."""
        try:
            return self.names.index(name)
        except ValueError:
            raise KeyError(f"no BVH joint named {name!r}") from None


@dataclass(frozen=True)
class BVHMotion:
    """A parsed BVH file: skeleton, per-frame channel values (T, C) and frame time in seconds."""

    skeleton: BVHSkeleton
    values: np.ndarray
    frame_time: float
    path: str = ""

    @property
    def num_frames(self) -> int:
        return int(self.values.shape[0])

    @property
    def fps(self) -> float:
        return 1.0 / self.frame_time

    def drop_first_frames(self, count: int) -> BVHMotion:
        """The motion without its first `count` frames (e.g. the T-pose frame some exporters add)."""
        return BVHMotion(self.skeleton, self.values[count:], self.frame_time, self.path)


class _Lines:
    """Whitespace-split tokens line by line, with 1-based line numbers for errors."""

    def __init__(self, text: str, path: str):
        self.lines = text.splitlines()
        self.pos = 0
        self.path = path

    def error(self, message: str, line: int | None = None) -> BVHError:
        line = self.pos if line is None else line
        return BVHError(f"{self.path}:{line}: {message}")

    def next_tokens(self) -> list[str]:
        """Tokens of the next non-empty line (BVHError at end of file)."""
        while self.pos < len(self.lines):
            tokens = self.lines[self.pos].split()
            self.pos += 1
            if tokens:
                return tokens
        raise self.error("unexpected end of file")


def _floats(lines: _Lines, tokens: list[str], count: int, what: str) -> np.ndarray:
    if len(tokens) != count:
        raise lines.error(f"{what} needs {count} numbers, got {len(tokens)}")
    try:
        return np.array([float(t) for t in tokens], dtype=np.float64)
    except ValueError:
        raise lines.error(f"{what} has a value that is not a number: {' '.join(tokens)}") from None


def _parse_joint(lines: _Lines, name: str, parent: int, out: dict) -> None:
    """Parse one JOINT/ROOT block after its name line, recursively, appending to `out`."""
    if lines.next_tokens() != ["{"]:
        raise lines.error(f"expected '{{' after joint {name!r}")
    index = len(out["names"])
    out["names"].append(name)
    out["parents"].append(parent)
    out["offsets"].append(None)
    out["channels"].append(())
    out["end_sites"].append(None)
    while True:
        tokens = lines.next_tokens()
        key = tokens[0]
        if key == "OFFSET":
            out["offsets"][index] = _floats(lines, tokens[1:], 3, "OFFSET")
        elif key == "CHANNELS":
            if len(tokens) < 2 or not tokens[1].isdigit():
                raise lines.error("CHANNELS needs a count")
            count = int(tokens[1])
            names = tuple(tokens[2:])
            if len(names) != count:
                raise lines.error(f"CHANNELS says {count} channels but lists {len(names)}")
            bad = [c for c in names if c not in _CHANNELS]
            if bad or len(set(names)) != len(names):
                raise lines.error(f"bad channel list {' '.join(names)} for joint {name!r}")
            out["channels"][index] = names
        elif key == "JOINT":
            if len(tokens) != 2:
                raise lines.error("JOINT needs one name")
            _parse_joint(lines, tokens[1], index, out)
        elif key == "End" and tokens[1:] == ["Site"]:
            if lines.next_tokens() != ["{"]:
                raise lines.error("expected '{' after End Site")
            offset_tokens = lines.next_tokens()
            if offset_tokens[0] != "OFFSET":
                raise lines.error("End Site needs an OFFSET")
            out["end_sites"][index] = _floats(lines, offset_tokens[1:], 3, "OFFSET")
            if lines.next_tokens() != ["}"]:
                raise lines.error("expected '}' closing End Site")
        elif key == "}":
            if out["offsets"][index] is None:
                raise lines.error(f"joint {name!r} has no OFFSET")
            return
        else:
            raise lines.error(f"unexpected {key!r} in joint {name!r}")


def parse_bvh(text: str, path: str = "<string>") -> BVHMotion:
    """Parse BVH text (CRLF or LF). Raises BVHError naming `path` and the line at fault."""
    lines = _Lines(text, path)
    if lines.next_tokens() != ["HIERARCHY"]:
        raise lines.error("expected HIERARCHY")
    tokens = lines.next_tokens()
    if tokens[0] != "ROOT" or len(tokens) != 2:
        raise lines.error("expected 'ROOT name'")
    tree: dict = {"names": [], "parents": [], "offsets": [], "channels": [], "end_sites": []}
    _parse_joint(lines, tokens[1], -1, tree)
    if len(set(tree["names"])) != len(tree["names"]):
        raise lines.error("joint names are not unique")
    skeleton = BVHSkeleton(
        names=tuple(tree["names"]),
        parents=np.array(tree["parents"], dtype=np.int64),
        offsets=np.stack(tree["offsets"]),
        channels=tuple(tree["channels"]),
        end_sites=tuple(tree["end_sites"]),
    )
    if lines.next_tokens() != ["MOTION"]:
        raise lines.error("expected MOTION")
    tokens = lines.next_tokens()
    if tokens[0] != "Frames:" or len(tokens) != 2 or not tokens[1].isdigit():
        raise lines.error("expected 'Frames: N'")
    num_frames = int(tokens[1])
    tokens = lines.next_tokens()
    if tokens[:2] != ["Frame", "Time:"] or len(tokens) != 3:
        raise lines.error("expected 'Frame Time: seconds'")
    frame_time = float(_floats(lines, tokens[2:], 1, "Frame Time")[0])
    if not frame_time > 0:
        raise lines.error("Frame Time must be positive")
    first = lines.pos + 1
    rows = [line for line in lines.lines[lines.pos:] if line.strip()]
    if len(rows) != num_frames:
        raise lines.error(f"header says {num_frames} frames, file has {len(rows)}", len(lines.lines))
    count = skeleton.num_channels
    values = np.empty((num_frames, count), dtype=np.float64)
    for i, row in enumerate(rows):
        tokens = row.split()
        if len(tokens) != count:
            raise lines.error(f"frame {i} has {len(tokens)} values, the hierarchy has {count} channels",
                              first + i)
        try:
            values[i] = [float(t) for t in tokens]
        except ValueError:
            raise lines.error(f"frame {i} has a value that is not a number", first + i) from None
    if not np.isfinite(values).all():
        raise lines.error("non-finite channel values")
    return BVHMotion(skeleton, values, frame_time, path)


def read_bvh(path: str | Path) -> BVHMotion:
    """Read a BVH file (BVHError naming the file if it is missing or malformed)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="latin-1")
    except OSError as exc:
        raise BVHError(f"{path}: cannot read: {exc}") from None
    return parse_bvh(text, str(path))


def local_transforms(motion: BVHMotion) -> tuple[np.ndarray, np.ndarray]:
    """Per-joint local rotations (T, J, 3, 3) and translations (T, J, 3) from the channel values."""
    sk = motion.skeleton
    T = motion.num_frames
    rotations = np.broadcast_to(np.eye(3), (T, sk.num_joints, 3, 3)).copy()
    translations = np.broadcast_to(sk.offsets, (T, sk.num_joints, 3)).copy()
    column = 0
    for j, channels in enumerate(sk.channels):
        cols = {name: column + k for k, name in enumerate(channels)}
        column += len(channels)
        for axis, name in enumerate(("Xposition", "Yposition", "Zposition")):
            if name in cols:
                translations[:, j, axis] += motion.values[:, cols[name]]
        rot = [c for c in channels if c.endswith("rotation")]
        if rot:
            seq = "".join(c[0] for c in rot)  # intrinsic, in listed order: R = R1 @ R2 @ R3
            angles = motion.values[:, [cols[c] for c in rot]]
            rotations[:, j] = Rotation.from_euler(seq.upper(), angles, degrees=True).as_matrix()
    return rotations, translations


def forward_kinematics(motion: BVHMotion) -> tuple[np.ndarray, np.ndarray]:
    """Global joint rotations (T, J, 3, 3) and positions (T, J, 3) in BVH units, vectorised over frames."""
    local_r, local_t = local_transforms(motion)
    parents = motion.skeleton.parents
    global_r = np.empty_like(local_r)
    global_p = np.empty_like(local_t)
    for j, parent in enumerate(parents):
        if parent < 0:
            global_r[:, j] = local_r[:, j]
            global_p[:, j] = local_t[:, j]
        else:
            global_r[:, j] = global_r[:, parent] @ local_r[:, j]
            global_p[:, j] = global_p[:, parent] + np.einsum("tab,tb->ta", global_r[:, parent], local_t[:, j])
    return global_r, global_p


def rest_positions(skeleton: BVHSkeleton) -> np.ndarray:
    """Joint positions (J, 3) of the skeleton with all channels zero (the offsets' rest pose)."""
    positions = np.zeros((skeleton.num_joints, 3))
    for j, parent in enumerate(skeleton.parents):
        positions[j] = skeleton.offsets[j] + (positions[parent] if parent >= 0 else 0.0)
    return positions
