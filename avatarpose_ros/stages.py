"""The processing stages of the refiner, as a list: each takes a window and the people so far.

`init` runs the core Initialiser (association, triangulation, tracking, SMPL fit) on the window's
keypoints, or passes an upstream tracker's people through. `full` then refines them with the
avatar-guided refinement of avatarpose_core.refine, keeping each person's avatar across windows.
"""
from __future__ import annotations

import dataclasses
import importlib
import logging
from typing import Protocol

from avatarpose_core.cameras import Camera
from avatarpose_core.capture import MultiViewFrame
from avatarpose_core.people import PeopleFrame

from .config import RefinerConfig
from .errors import RefinerError

log = logging.getLogger(__name__)


class Stage(Protocol):
    """One step of the pipeline over a window of time-ordered frames."""

    name: str

    def run(self, frames: list[MultiViewFrame], people: list[PeopleFrame] | None) -> list[PeopleFrame]:
        """Return one PeopleFrame per frame (same index and stamp); `people` is the previous stage's
        result (None before the first stage, or the upstream tracker's people when they come in)."""


def _initialiser_class():
    try:
        module = importlib.import_module("avatarpose_core.init.initialiser")
    except ImportError as exc:
        raise RefinerError(f"the init stage needs avatarpose_core.init.initialiser.Initialiser, which cannot be "
                           f"imported: {exc}") from exc
    return module


#: Init presets as InitConfig overrides (nested configs as dicts); the core defines none yet.
#: "joints" skips the SMPL fit: tracked 3D joints only (zero SMPL parameters), for low latency.
INIT_PRESETS: dict[str, dict] = {"default": {}, "joints": {"fit_smpl": False}}


def _init_config(module, preset: str):
    """The Initialiser's InitConfig for `preset` (the core's own `InitConfig.preset(name)` where it has one)."""
    config_cls = module.InitConfig
    if hasattr(config_cls, "preset"):
        try:
            return config_cls.preset(preset)
        except Exception as exc:
            raise RefinerError(f"init stage: preset {preset!r}: {exc}") from exc
    if preset not in INIT_PRESETS:
        raise RefinerError(f"init stage: unknown preset {preset!r}; choose from {', '.join(INIT_PRESETS)}")
    config = config_cls()
    changes = {}
    for name, value in INIT_PRESETS[preset].items():
        part = getattr(config, name)
        changes[name] = dataclasses.replace(part, **value) if isinstance(value, dict) else value
    return dataclasses.replace(config, **changes)


class InitStage:
    """Initialisation: the core Initialiser over each window (it keeps track ids across windows)."""

    name = "init"

    def __init__(self, config: RefinerConfig):
        self.config = config
        self._module = _initialiser_class()
        self._init_config = _init_config(self._module, config.preset)
        if config.offline and hasattr(self._init_config, "stitch"):   # one window of the whole bag
            self._init_config = dataclasses.replace(self._init_config, stitch=True)
        self._body_model = None
        self._initialiser = None
        self._done: dict[int, PeopleFrame] = {}  # frame index -> result, for overlapping windows

    def _body(self):
        if self._body_model is None:
            from avatarpose_core.body import load_body_model
            self._body_model = load_body_model(self.config.body_model or None, device=self.config.device)
        return self._body_model

    def run(self, frames: list[MultiViewFrame], people: list[PeopleFrame] | None) -> list[PeopleFrame]:
        """The Initialiser tracks frame after frame, so only frames it has not seen go in (overlapping
        windows reuse its earlier results for their context frames)."""
        if people is not None:  # an upstream tracker already initialised them
            return people
        if self._initialiser is None:
            cameras: dict[str, Camera] = {}
            for frame in frames:
                cameras.update(frame.cameras)
            fits = getattr(self._init_config, "fit_smpl", True)  # no body model to load for joints only
            self._initialiser = self._module.Initialiser(cameras, self._init_config,
                                                         body_model=self._body() if fits else None)
        new = [f for f in frames if f.index not in self._done]
        for run in runs_of_one_calibration(new):  # a calibration that changes or arrives late splits the window
            self._initialiser.set_cameras({n: c for f in run for n, c in f.cameras.items()})
            for result in self._initialiser.process_window(run):
                self._done[result.index] = result
        out = [self._done[f.index] for f in frames]
        oldest = frames[0].index
        for index in [i for i in self._done if i < oldest]:
            del self._done[index]
        return out


def runs_of_one_calibration(frames: list[MultiViewFrame]) -> list[list[MultiViewFrame]]:
    """Consecutive frames split where a camera's calibration differs from the one it had earlier in the
    run (cameras that only appear do not split)."""
    runs: list[list[MultiViewFrame]] = []
    seen: dict[str, Camera] = {}
    for frame in frames:
        if not runs or any(n in seen and seen[n] != c for n, c in frame.cameras.items()):
            runs.append([])
            seen = {}
        runs[-1].append(frame)
        seen.update(frame.cameras)
    return runs


class FullStage:
    """Avatar-guided refinement (avatarpose_core.refine.Refiner) of the init stage's people.

    Each tracked person's avatar is kept across windows and warm-started, not relearned; a person not
    seen for `avatar_timeout` seconds of stamps loses theirs (so memory stays bounded live).
    """

    name = "full"

    def __init__(self, config: RefinerConfig):
        if not (config.use_images and config.use_masks):
            raise RefinerError("stage 'full' renders avatars against the images and union masks: set use_images "
                               "and use_masks (or run --stage init)")
        from avatarpose_core.refine import RefineConfig, RefineError, Refiner
        try:
            refine_config = RefineConfig.preset(config.refine_preset, seed=config.seed)
        except RefineError as exc:
            raise RefinerError(f"stage 'full': {exc}") from exc
        from avatarpose_core.body import load_body_model
        self.config = config
        self._refiner = Refiner(load_body_model(config.body_model or None, device=config.device), refine_config)
        self.avatars: dict = {}
        self._last_seen: dict[int, int] = {}
        self.last_stats = None
        self.init_people: list[PeopleFrame] = []   # the init stage's people of the last window (summaries)

    def run(self, frames: list[MultiViewFrame], people: list[PeopleFrame] | None) -> list[PeopleFrame]:
        if people is None:
            raise RefinerError("stage 'full' needs the init stage's people")
        self.init_people = list(people)
        result = self._refiner.refine(frames, people, avatars=self.avatars, progress=self.config.progress)
        self.avatars, self.last_stats = result.avatars, result.stats
        for frame in result.people:
            for person in frame.people:
                self._last_seen[person.track_id] = frame.stamp_ns
        for tid in drop_stale_avatars(self.avatars, self._last_seen, frames[-1].stamp_ns, self.config.avatar_timeout):
            log.info("person %d not seen for %.1f s: avatar dropped", tid, self.config.avatar_timeout)
        return result.people


def drop_stale_avatars(avatars: dict, last_seen: dict[int, int], now_ns: int, timeout_s: float) -> list[int]:
    """Forget the people last seen more than `timeout_s` before `now_ns` (their avatars and stamps);
    returns their track ids."""
    stale = [t for t, last in last_seen.items() if now_ns - last > int(timeout_s * 1e9)]
    for tid in stale:
        last_seen.pop(tid)
        avatars.pop(tid, None)
    return stale


STAGE_CHAIN = {"init": ("init",), "full": ("init", "full")}
_STAGES = {"init": InitStage, "full": FullStage}


def build_stages(config: RefinerConfig) -> list[Stage]:
    """The stages `config.stage` asks for, in order (`full` = init, then refinement).

    Raises:
        RefinerError: a stage is not available; says which and what to run instead.
    """
    return [_STAGES[name](config) for name in STAGE_CHAIN[config.stage]]

