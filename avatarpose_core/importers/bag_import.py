"""A recording folder -> a capture bag, through `rosmsg.capture_bag.write_capture_bag` (the one bag writer).

The bag is written under a temporary sibling and renamed into place when complete, so a bad file found
halfway (or Ctrl-C) leaves nothing at the output path; an existing output is never overwritten.
"""
from __future__ import annotations

import shutil
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

from tqdm import tqdm

from avatarpose_core.rosmsg import BagError
from avatarpose_core.rosmsg.capture_bag import write_capture_bag

from .capture import ImportedCapture
from .easymocap import calibration_files, read_easymocap
from .errors import ImporterError
from .fourda import is_4da_folder, read_4da

FORMATS = ("auto", "easymocap", "4da")


@dataclass
class ImportResult:
    output: Path
    source: str
    frames: int
    cameras: list[str]
    skeleton: str
    has_images: bool
    has_masks: bool
    renamed: dict[str, str] = field(default_factory=dict)
    seconds: float = 0.0


def detect_format(folder: Path) -> str:
    """"easymocap" (intri.yml + extri.yml) or "4da" (calibration.json + detection/); else ImporterError."""
    if is_4da_folder(folder):
        return "4da"
    if calibration_files(folder) is not None:
        return "easymocap"
    raise ImporterError(f"{folder}: neither an EasyMocap folder (intri.yml and extri.yml, in it or in calibration/) "
                        f"nor a 4D Association one (calibration.json and detection/)")


def open_folder(folder: str | Path, fmt: str = "auto", *, fps: float = 30.0, max_frames: int | None = None,
                masks: str | None = None) -> ImportedCapture:
    """Read a recording folder in format `fmt` (one of FORMATS); `masks` names an EasyMocap mask folder."""
    folder = Path(folder)
    if not folder.is_dir():
        raise ImporterError(f"{folder}: not a folder")
    if fmt not in FORMATS:
        raise ImporterError(f"unknown format {fmt!r}; use one of {', '.join(FORMATS)}")
    if not fps > 0:
        raise ImporterError(f"fps must be > 0, got {fps}")
    if max_frames is not None and max_frames < 1:
        raise ImporterError(f"max_frames must be >= 1, got {max_frames}")
    fmt = detect_format(folder) if fmt == "auto" else fmt
    if fmt == "4da":
        if masks is not None:
            raise ImporterError(f"{folder}: the 4D Association format has no masks (got masks={masks!r})")
        return read_4da(folder, fps=fps, max_frames=max_frames)
    return read_easymocap(folder, fps=fps, max_frames=max_frames, masks=masks)


def import_to_bag(folder: str | Path, out: str | Path, fmt: str = "auto", *, fps: float = 30.0,
                  max_frames: int | None = None, masks: str | None = None, progress: bool = True) -> ImportResult:
    """Import `folder` into a new MCAP capture bag `out` (topics of docs/architecture.md, stamps i / fps).

    Raises:
        ImporterError: `out` exists, or a file of the folder is bad (named).
    """
    start = time.perf_counter()
    out = Path(out)
    if out.exists():
        raise ImporterError(f"{out} exists already; not overwriting it")
    capture = open_folder(folder, fmt, fps=fps, max_frames=max_frames, masks=masks)
    out.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{out.name}.partial-", dir=out.parent))
    try:
        frames = tqdm(capture.frames(), total=capture.num_frames, unit="frame", desc="import", disable=not progress)
        try:
            count = write_capture_bag(staging / out.name, capture.cameras, frames, skeleton=capture.skeleton,
                                      images=capture.has_images, masks=capture.has_masks)
        except BagError as exc:
            raise ImporterError(str(exc)) from exc
        finally:
            frames.close()
        (staging / out.name).rename(out)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return ImportResult(out, capture.source, count, list(capture.cameras), capture.skeleton, capture.has_images,
                        capture.has_masks, capture.renamed, time.perf_counter() - start)
