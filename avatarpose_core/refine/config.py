"""Typed configuration of pose refinement: loss weights, ray sampling, the optimisation schedule, presets.

Experiments differ by config, never by edited code: the benchmark's ablations are `RefineConfig.preset(
name).ablation("no_colour")` and friends. Values follow the authors' release where it has one (see
`PoseLossWeights`); the "cpu_fast" preset shortens the schedule and raises the learning rates so that a
window of two people refines in one to three minutes on two CPU cores (8 frames: ~66 s on one thread,
bench.refine; the 16-frame sample bag: 67 s for the whole run on a quiet machine, 176 s on a busy one).
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

from avatarpose_core.avatar.trainer import AvatarTrainerConfig
from avatarpose_core.refine.errors import RefineError


@dataclass(frozen=True)
class PoseLossWeights:
    """Weights of the pose-stage terms; 0 switches a term off.

    rgb: Huber colour of the layered rendering vs the image (release x10).
    silhouette: cross-entropy of the rendered opacity vs the union mask, at the release's weight for its
        alpha term (x0.05, applied there as a logits loss to a probability; here a true BCE). Ten times
        more made the sample handshake worse (bench.refine, cmu_handshake: 46.8 mm, 40.6 mm without it).
    silhouette_floor: the BCE ignores mask pixels that no avatar reaches (opacity below the floor: out of
        reach beyond the 5 cm shell, or another person's). Without it the term made the CMU handshake worse
        than no silhouette at all (46.5 vs 42.1 mm, 8 frames); with 0.05 better (41.0 mm).
    pose_reg: L2 of the body-pose change from the initial pose (release: pose L2 x1e-3).
    angle_prior: SMPLify's exp prior on bending elbows and knees backwards (release x1e-2).
    smooth_velocity, smooth_acceleration: temporal smoothness of translation, root orientation and joint
        angles over the window (release x1; the release never smooths root orientation, a key typo).
    collision: symmetric avatar collision at points where people meet (`losses.volume_collision_loss`;
        the release: x5e-3 on ray samples, last pose block only; see `collision_rounds`). At x5e-3 it did
        not separate two bodies pushed 3 cm into each other within a short block, x0.5 did; x1 in every
        block pushed a clothed hugging pair apart (89 mm against 33 at init: their learned avatars, clothes
        included, overlap where the bodies touch), so x0.2 in the last block only (bench.refine).
    shape_reg: L2 of the shape change from the initial betas.
    keypoints: reprojection of the detector's keypoints (beyond the paper; `refine.keypoints` says why).
    """

    rgb: float = 10.0
    silhouette: float = 0.05
    silhouette_floor: float | None = 0.05
    pose_reg: float = 0.05
    angle_prior: float = 1e-2
    smooth_velocity: float = 0.1
    smooth_acceleration: float = 1.0
    collision: float = 0.2
    shape_reg: float = 1e-2
    keypoints: float = 10.0


@dataclass(frozen=True)
class PoseRaySampling:
    """Rays of one pose step per view: shares inside the mask, in the band around its edge (where a
    silhouette error shows) and uniform in the padded mask box (release 60/30/10); and the points per
    ordered pair of people where the collision term looks (`losses.volume_collision_loss`)."""

    rays_per_view: int = 1024
    inside: float = 0.6
    edge: float = 0.3
    uniform: float = 0.1
    edge_band_px: int = 4
    views_per_step: int = 2
    collision_points: int = 2048


@dataclass(frozen=True)
class PoseOptimConfig:
    """Adam on the pose parameterisation (`parameters.PoseParameters`), polynomial decay per block.

    lr_mlp: the per-person pose MLP (release 1e-3). lr_root, lr_transl, lr_shape: per-frame root
    orientation and translation deltas, the shared shape delta (release 1e-5 each, over ~200k
    iterations; a short CPU schedule needs larger steps). hidden: width of the MLP's 3 hidden layers.
    mlp_scale: the MLP's output is multiplied by this (release 1). Adam moves each weight by about the
    learning rate, so the output moves by about lr x the sum of the last hidden activations (~4 at
    initialisation): 1e-3 rad a step, 5 degrees over a short block. A scale of 10 lets a few hundred
    steps correct a 20-degree joint without raising the hidden layers' rate (which destabilises them).
    lr_pose: an optional per-frame body-pose residual (beyond the release; 0 = off).
    """

    iterations: int = 300
    time_limit_s: float | None = None
    lr_mlp: float = 1e-3
    lr_root: float = 1e-5
    lr_transl: float = 1e-5
    lr_shape: float = 1e-5
    lr_pose: float = 0.0
    hidden: int = 128
    mlp_scale: float = 1.0
    adam_betas: tuple[float, float] = (0.9, 0.99)
    decay_power: float = 1.5


#: How avatars and poses are optimised: alternating blocks (the paper) or one joint block (its ablation).
MODES = ("alternating", "joint")


@dataclass(frozen=True)
class RefineConfig:
    """Everything a `Refiner` needs.

    rounds: N avatar blocks alternating with N pose blocks. first_avatar: the avatar trainer for the first
    block (fresh avatars, from the initial poses); later_avatar: the trainer of the following blocks
    (warm-started). collision_rounds: the pose blocks (0-based) where the collision term is on (the
    release: the last one only). mode "joint": after the first avatar block, one block optimising fields
    and poses together for the same number of pose steps as all pose blocks of "alternating".
    """

    rounds: int = 4
    first_avatar: AvatarTrainerConfig = field(default_factory=lambda: AvatarTrainerConfig.preset("release"))
    later_avatar: AvatarTrainerConfig = field(default_factory=lambda: AvatarTrainerConfig.preset(
        "release", iterations=5000))
    pose: PoseOptimConfig = field(default_factory=PoseOptimConfig)
    losses: PoseLossWeights = field(default_factory=PoseLossWeights)
    rays: PoseRaySampling = field(default_factory=PoseRaySampling)
    collision_rounds: tuple[int, ...] | None = None   # None: the last pose block only
    mode: str = "alternating"
    seed: int = 0

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise RefineError(f"refine mode must be one of {', '.join(MODES)}, got {self.mode!r}")
        if self.rounds < 1:
            raise RefineError(f"refine rounds must be >= 1, got {self.rounds}")

    def collision_on(self, block: int) -> bool:
        rounds = self.collision_rounds if self.collision_rounds is not None else (self.rounds - 1,)
        return self.losses.collision > 0 and block in rounds

    @classmethod
    def preset(cls, name: str, **overrides) -> "RefineConfig":
        """"cpu_fast" (2 CPU cores, one to three minutes per 8-16-frame window of two people),
        "gpu_quality" (the release's sizes, one GPU) or "preview" (one short round: a quick look)."""
        if name not in PRESETS:
            raise RefineError(f"unknown refine preset {name!r}; choose from {', '.join(sorted(PRESETS))}")
        return replace(PRESETS[name](), **overrides)

    def ablation(self, name: str) -> "RefineConfig":
        """This config with one part switched off: "no_colour", "no_silhouette", "no_collision", "joint"."""
        if name == "no_colour":
            return replace(self, losses=replace(self.losses, rgb=0.0))
        if name == "no_silhouette":
            return replace(self, losses=replace(self.losses, silhouette=0.0))
        if name == "no_collision":
            return replace(self, losses=replace(self.losses, collision=0.0))
        if name == "no_keypoints":
            return replace(self, losses=replace(self.losses, keypoints=0.0))
        if name == "joint":
            return replace(self, mode="joint")
        raise RefineError(f"unknown ablation {name!r}; choose from {', '.join(ABLATIONS)}")


ABLATIONS = ("no_colour", "no_silhouette", "no_collision", "no_keypoints", "joint")


def _cpu_fast() -> RefineConfig:
    avatar = AvatarTrainerConfig.preset("cpu_fast")
    return RefineConfig(
        rounds=2,
        first_avatar=replace(avatar, iterations=250, time_limit_s=None, field_init_steps=100),
        later_avatar=replace(avatar, iterations=100, time_limit_s=None, field_init_steps=0),
        pose=PoseOptimConfig(iterations=100, lr_mlp=1e-3, lr_root=3e-3, lr_transl=2e-3, lr_shape=3e-3),
        rays=PoseRaySampling(rays_per_view=768, views_per_step=2),
        collision_rounds=None,
    )


def _gpu_quality() -> RefineConfig:
    avatar = AvatarTrainerConfig.preset("release")
    return RefineConfig(
        rounds=4,
        first_avatar=replace(avatar, iterations=20000),
        later_avatar=replace(avatar, iterations=5000),
        pose=PoseOptimConfig(iterations=2000, lr_mlp=1e-3, lr_root=1e-3, lr_transl=5e-4, lr_shape=1e-3),
        rays=PoseRaySampling(rays_per_view=4096, views_per_step=4),
    )


def _preview() -> RefineConfig:
    """A quick look (seconds on small captures): one short round; the tests' preset too."""
    avatar = AvatarTrainerConfig.preset("cpu_fast")
    return RefineConfig(
        rounds=1,
        first_avatar=replace(avatar, iterations=30, time_limit_s=None, field_init_steps=30),
        later_avatar=replace(avatar, iterations=20, time_limit_s=None, field_init_steps=0),
        pose=PoseOptimConfig(iterations=40, lr_mlp=1e-3, lr_root=3e-3, lr_transl=2e-3, lr_shape=3e-3),
        rays=PoseRaySampling(rays_per_view=512, views_per_step=1),
        collision_rounds=(0,),
    )


PRESETS = {"cpu_fast": _cpu_fast, "gpu_quality": _gpu_quality, "preview": _preview}
