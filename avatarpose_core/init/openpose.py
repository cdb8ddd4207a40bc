"""OpenPose BODY_25 bottom-up detections (as 4D Association releases them) and their grouping into people.

File format (4D Association `detection/{cam}.txt`): a header `4 F` (4 = BODY_25, F frames); per frame, for
each of the 25 joints a count n and then 3 rows of n values (x / (W-1), y / (H-1), confidence); then for each
of the 26 limbs of `PAF_LIMBS` an (n_a, n_b) matrix of raw part-affinity scores between the candidates of
its two joints. Values are whitespace-separated, so the parser reads tokens and keeps line numbers only to
name the line at fault.

Grouping follows OpenPose's greedy assembly: limbs in tree order, one-to-one connections by descending
affinity per limb, and a connection grows, starts or merges people.
"""
from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from avatarpose_core.capture.keypoints import PersonKeypoints2D
from avatarpose_core.init.errors import InitError

log = logging.getLogger(__name__)

NUM_JOINTS = 25
#: The 26 BODY_25 part-affinity limbs in OpenPose's (and the file's) order.
PAF_LIMBS: tuple[tuple[int, int], ...] = tuple(zip(
    (1, 9, 10, 8, 8, 12, 13, 1, 2, 3, 2, 1, 5, 6, 5, 1, 0, 0, 15, 16, 14, 19, 14, 11, 22, 11),
    (8, 10, 11, 9, 12, 13, 14, 2, 3, 4, 17, 5, 6, 7, 18, 0, 15, 16, 17, 18, 19, 20, 21, 22, 23, 24)))
#: 4D Association raises raw PAF scores to this power when loading.
PAF_EXPONENT = 0.2
#: Format code of BODY_25 in the header.
BODY25_FORMAT = 4


@dataclass
class DetectionFrame:
    """One view's bottom-up detections at one frame.

    Attributes:
        candidates: per joint, (n_j, 3) rows (x, y, confidence) in pixels.
        pafs: per limb of `PAF_LIMBS`, (n_a, n_b) affinities (already raised to `PAF_EXPONENT`).
    """
    candidates: list[np.ndarray]
    pafs: list[np.ndarray]


class _Tokens:
    """Whitespace tokens of a text file, converted to numbers in one pass; the line of a token is worked out
    only when an error needs it."""

    def __init__(self, path: Path) -> None:
        self.path = path
        try:
            self.text = path.read_text()
        except (OSError, UnicodeDecodeError) as exc:
            raise InitError(f"{path}: cannot read detections ({exc})") from None
        self.words = self.text.split()
        try:
            self.numbers = np.array(self.words, dtype=np.float64)
        except ValueError:  # some token is not a number: NaN there, reported when a read reaches it
            self.numbers = np.array([float(v) if _is_number(v) else np.nan for v in self.words], dtype=np.float64)
        self.all_finite = bool(np.isfinite(self.numbers).all())  # then no read needs checking
        self.pos = 0

    def __len__(self) -> int:
        return len(self.words)

    def where(self, pos: int | None = None) -> str:
        pos = self.pos if pos is None else pos
        if pos >= len(self.words):
            return f"{self.path}: end of file"
        per_line = np.cumsum([len(line.split()) for line in self.text.splitlines()])
        return f"{self.path}:{int(np.searchsorted(per_line, pos, side='right')) + 1}"

    def take(self, n: int, what: str) -> np.ndarray:
        if self.pos + n > len(self.words):
            raise InitError(f"{self.where()}: file ends while reading {what} "
                            f"(needed {n} values, {len(self.words) - self.pos} left)")
        out = self.numbers[self.pos:self.pos + n]
        if not self.all_finite and not np.isfinite(out).all():
            self.pos += int(np.argmin(np.isfinite(out)))
            word = self.words[self.pos]
            if not _is_number(word):
                raise InitError(f"{self.where()}: {what}: {word!r} is not a number")
            raise InitError(f"{self.where()}: {what}: non-finite value")
        self.pos += n
        return out

    def take_count(self, what: str) -> int:
        here = self.pos
        value = self.take(1, what)[0]
        if value < 0 or value != int(value):
            raise InitError(f"{self.where(here)}: {what} must be a non-negative integer, got {value:g}")
        return int(value)


def _is_number(text: str) -> bool:
    try:
        float(text)
        return True
    except ValueError:
        return False


def read_detections(path: str | Path, width: int, height: int) -> list[DetectionFrame]:
    """Read a 4D Association BODY_25 detection file.

    Args:
        path: the `{cam}.txt` file; width, height: that camera's image size (coordinates are stored
            divided by W-1 and H-1).
    Raises:
        InitError naming the file and line of a malformed value, count or header.
    """
    path = Path(path)
    tokens = _Tokens(path)
    fmt = tokens.take_count("header skeleton format")
    if fmt != BODY25_FORMAT:
        raise InitError(f"{path}:1: skeleton format {fmt} is not BODY_25 ({BODY25_FORMAT})")
    num_frames = tokens.take_count("header frame count")
    scale = np.array([width - 1.0, height - 1.0, 1.0])
    frames = []
    for f in range(num_frames):
        candidates = []
        for j in range(NUM_JOINTS):
            n = tokens.take_count(f"frame {f} joint {j} candidate count")
            rows = tokens.take(3 * n, f"frame {f} joint {j} candidates").reshape(3, n)
            candidates.append(rows.T * scale)
        pafs = []
        for k, (a, b) in enumerate(PAF_LIMBS):
            na, nb = len(candidates[a]), len(candidates[b])
            raw = tokens.take(na * nb, f"frame {f} limb {k} ({a}-{b}) affinities").reshape(na, nb)
            if (raw < 0).any():
                raise InitError(f"{tokens.where()}: frame {f} limb {k}: negative affinity")
            pafs.append(raw ** PAF_EXPONENT)
        frames.append(DetectionFrame(candidates, pafs))
    if tokens.pos != len(tokens):
        raise InitError(f"{tokens.where()}: {len(tokens) - tokens.pos} values after the "
                        f"{num_frames} frames announced in the header")
    return frames


@dataclass(frozen=True)
class AssemblyConfig:
    """Greedy PAF assembly thresholds (affinities after `PAF_EXPONENT`)."""
    min_affinity: float = 0.35      # weaker connections are never made
    min_joints: int = 4             # people with fewer joints are dropped
    min_mean_score: float = 0.2     # ... and those whose mean joint confidence is lower


def assemble_people(frame: DetectionFrame, config: AssemblyConfig = AssemblyConfig()) -> list[PersonKeypoints2D]:
    """Group one view's candidates into people (OpenPose greedy assembly).

    Returns:
        one BODY_25 `PersonKeypoints2D` per person (missing joints NaN with score 0), strongest first.
    """
    cands = frame.candidates
    owner = [np.full(len(c), -1, dtype=np.int64) for c in cands]   # person index of each candidate
    people: list[np.ndarray] = []                                   # (25,) candidate index or -1
    for k, (a, b) in enumerate(PAF_LIMBS):
        paf = frame.pafs[k]
        if paf.size == 0:
            continue
        ia, ib = np.nonzero(paf > config.min_affinity)
        order = np.argsort(-paf[ia, ib], kind="stable")
        used_a, used_b = set(), set()
        for i, j in zip(ia[order], ib[order]):
            if i in used_a or j in used_b:
                continue
            used_a.add(i)
            used_b.add(j)
            pa, pb = owner[a][i], owner[b][j]
            if pa < 0 and pb < 0:
                slots = np.full(NUM_JOINTS, -1, dtype=np.int64)
                slots[a], slots[b] = i, j
                people.append(slots)
                owner[a][i] = owner[b][j] = len(people) - 1
            elif pa >= 0 and pb < 0:
                if people[pa][b] < 0:
                    people[pa][b] = j
                    owner[b][j] = pa
            elif pb >= 0 and pa < 0:
                if people[pb][a] < 0:
                    people[pb][a] = i
                    owner[a][i] = pb
            elif pa != pb and not ((people[pa] >= 0) & (people[pb] >= 0)).any():
                merged = np.maximum(people[pa], people[pb])
                people[pa] = merged
                people[pb] = np.full(NUM_JOINTS, -1, dtype=np.int64)
                for jj in np.nonzero(merged >= 0)[0]:
                    owner[jj][merged[jj]] = pa
    out = []
    for slots in people:
        present = np.nonzero(slots >= 0)[0]
        if len(present) < config.min_joints:
            continue
        rows = np.stack([cands[j][slots[j]] for j in present])
        if rows[:, 2].mean() < config.min_mean_score:
            continue
        points = np.full((NUM_JOINTS, 2), np.nan, dtype=np.float32)
        scores = np.zeros(NUM_JOINTS, dtype=np.float32)
        points[present], scores[present] = rows[:, :2], rows[:, 2]
        out.append(PersonKeypoints2D(points=points, scores=scores, skeleton="body25"))
    out.sort(key=lambda p: -float(p.scores.sum()))
    return out
