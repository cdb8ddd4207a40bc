"""Avatar learning from multi-view frames with given poses (the avatar stage of AvatarPose).

Every step renders patches inside the union mask (plus uniform rays in the people's box, which teach
empty space) from random (frame, camera) views with the layered renderer and minimises Huber colour +
opacity-vs-mask + layer entropy + hard-surface terms + density outside the occupancy grid. Adam (betas
(0.9, 0.99), eps 1e-15) with polynomial decay (1 - k/K)^1.5 as the release; with a time budget the decay
runs over whichever of steps or time is further along. Beyond the release (`field_init_steps` > 0, the
"cpu_fast" preset): fresh fields first fit the canonical body mesh and the vertex colours seen in the
training views (`shape_init`), so training starts from an opaque, roughly textured body.
The avatars are kept in `AvatarTrainer.avatars` (track id -> PersonAvatar) so a later window, or the
next avatar block of the alternating optimisation, warm-starts from them.
"""
from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field, replace
from typing import Callable, Sequence

import torch
from tqdm.auto import tqdm

from avatarpose_core.avatar import losses
from avatarpose_core.avatar.deformer import SkinnedBody, canonical_vertices
from avatarpose_core.avatar.encoding import HashGridConfig
from avatarpose_core.avatar.errors import AvatarError
from avatarpose_core.avatar.field import FieldConfig
from avatarpose_core.avatar.occupancy import OccupancyConfig
from avatarpose_core.avatar.person import AvatarConfig, PersonAvatar
from avatarpose_core.avatar.renderer import LayeredRenderer, RendererConfig
from avatarpose_core.avatar.sampler import SamplerConfig
from avatarpose_core.avatar.shape_init import fit_field_to_body
from avatarpose_core.avatar.views import (build_views, frame_bodies, mean_vertex_colours, sample_box_pixels,
                                          sample_patches)
from avatarpose_core.capture import MultiViewFrame
from avatarpose_core.people import PeopleFrame

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class AvatarLossWeights:
    """Weights of the avatar-stage terms (release values by default)."""

    rgb: float = 1.0
    opacity: float = 0.1
    opacity_kind: str = "mse"
    layer: float = 1e-3
    hard_surface_alpha: float = 0.1
    hard_surface_weights: float = 0.1
    density_outside: float = 0.1
    density_outside_points: int = 2048


@dataclass(frozen=True)
class AvatarTrainerConfig:
    """Everything the avatar stage needs; presets in `AvatarTrainerConfig.preset(name)`."""

    avatar: AvatarConfig = field(default_factory=AvatarConfig)
    renderer: RendererConfig = field(default_factory=RendererConfig)
    losses: AvatarLossWeights = field(default_factory=AvatarLossWeights)
    iterations: int = 2000
    views_per_step: int = 1
    patches_per_person: int = 8
    patch_size: int = 32
    box_rays: int = 0
    lr: float = 1e-3
    adam_betas: tuple[float, float] = (0.9, 0.99)
    adam_eps: float = 1e-15
    decay_power: float = 1.5
    occupancy_update_every: int = 20
    field_init_steps: int = 0
    occupancy_warmup: int = 100
    time_limit_s: float | None = None
    seed: int = 0

    @classmethod
    def preset(cls, name: str, **overrides) -> "AvatarTrainerConfig":
        """"release": the release's sizes (GPU-scale); "cpu_fast": sized for 2 CPU cores (see PRESETS)."""
        if name not in PRESETS:
            raise AvatarError(f"unknown avatar trainer preset {name!r}; choose from {sorted(PRESETS)}")
        return replace(PRESETS[name], **overrides)


PRESETS: dict[str, AvatarTrainerConfig] = {
    "release": AvatarTrainerConfig(iterations=20000),
    # CPU (2 cores, 120 s): 8 levels (finest ~7 mm in the canonical cube, the 256x192 views resolve ~1.6
    # cm) and a 2^16 table; 1 cm steps; one view of small patches per step and lr 1e-2 (more, cheaper
    # steps converge faster in a short budget); fields start from the body mesh and its vertex colours.
    "cpu_fast": AvatarTrainerConfig(
        avatar=AvatarConfig(field=FieldConfig(encoding=HashGridConfig(levels=8, log2_hashmap_size=16)),
                            occupancy=OccupancyConfig()),
        renderer=RendererConfig(sampler=SamplerConfig(min_step=0.01, max_samples=128)),
        iterations=2000, views_per_step=1, patches_per_person=4, patch_size=12, box_rays=128, lr=1e-2,
        occupancy_update_every=25, occupancy_warmup=1, field_init_steps=200, time_limit_s=120.0,
    ),
}


@dataclass
class AvatarFitStats:
    """What a fit did: steps run, wall seconds, and the last loss terms."""

    steps: int
    seconds: float
    last_losses: dict[str, float]


def model_device(body_model) -> torch.device:
    """The device of the body model's tensors (CPU for a model without any)."""
    for name in ("v_template", "lbs_weights"):
        tensor = getattr(body_model, name, None)
        if isinstance(tensor, torch.Tensor):
            return tensor.device
    return torch.device("cpu")


def polynomial_decay(step: float, total: float, power: float) -> float:
    """Learning-rate factor (1 - step/total)^power, floored at 0."""
    return max(0.0, 1.0 - step / max(total, 1)) ** power


class AvatarTrainer:
    """Learns one avatar per person of a window of frames with fixed poses."""

    def __init__(self, body_model: SkinnedBody, config: AvatarTrainerConfig = AvatarTrainerConfig(),
                 avatars: dict[int, PersonAvatar] | None = None):
        self.body_model = body_model
        self.config = config
        self.avatars: dict[int, PersonAvatar] = dict(avatars or {})
        self.renderer = LayeredRenderer(config.renderer)
        self.device = model_device(body_model)   # avatars, views and losses live where the body model does

    def _ensure_avatars(self, people: Sequence[PeopleFrame], generator: torch.Generator) -> tuple[list[int], list[int]]:
        """Create avatars for new track ids; returns all track ids (sorted) and the new ones."""
        track_ids = sorted({p.track_id for frame in people for p in frame.people})
        new = []
        for tid in track_ids:
            if tid not in self.avatars:
                first = next(p for frame in people for p in frame.people if p.track_id == tid)
                betas = torch.as_tensor(first.betas[: int(getattr(self.body_model, "num_betas", 10))],
                                        dtype=torch.float32)
                self.avatars[tid] = PersonAvatar.create(self.body_model, betas.to(self.device), self.config.avatar,
                                                        generator).to(self.device)
                new.append(tid)
        return track_ids, new

    def _init_fields(self, track_ids: list[int], new: list[int], people: Sequence[PeopleFrame], views,
                     bodies) -> None:
        """Fit fresh fields to the canonical body shape and the vertex colours seen in the training views
        (`shape_init`), if configured and the body model has faces."""
        steps = self.config.field_init_steps
        faces = getattr(self.body_model, "faces", None)
        if steps <= 0 or not new or faces is None or len(faces) == 0:
            return
        colours, seen = mean_vertex_colours(views, bodies)
        for tid in new:
            p = track_ids.index(tid)
            first = next(q for frame in people for q in frame.people if q.track_id == tid)
            betas = torch.as_tensor(first.betas[: int(getattr(self.body_model, "num_betas", 10))],
                                    dtype=torch.float32).reshape(1, -1)
            with torch.no_grad():
                canon = canonical_vertices(self.body_model, betas, self.config.avatar.deformer.hip_angle)[0]
            accuracy = fit_field_to_body(self.avatars[tid].field, canon, torch.as_tensor(faces), steps,
                                         colours[p], seen[p], seed=self.config.seed)
            logger.info("avatar %d initialised from the body mesh and %.0f%% of its vertices' colours "
                        "(%d steps, %.1f%% inside/outside correct)", tid, 100 * seen[p].mean(), steps,
                        100 * accuracy)

    def fit(self, frames: Sequence[MultiViewFrame], people: Sequence[PeopleFrame],
            cameras: Sequence[str] | None = None, progress: bool = True,
            callback: Callable[[int, float], None] | None = None) -> AvatarFitStats:
        """Train the avatars on these frames (all cameras unless `cameras` names some).

        Args:
            frames: multi-view frames with images and union masks.
            people: the poses of the same frames (same order), every person in every frame.
            callback: called as callback(step, training_seconds) after each step; time spent inside it
                is not counted as training time.
        Returns:
            AvatarFitStats.
        """
        if len(frames) != len(people) or not frames:
            raise AvatarError(f"avatar fit: {len(frames)} frames but {len(people)} people frames")
        cfg = self.config
        gen = torch.Generator().manual_seed(cfg.seed)
        setup_start = time.perf_counter()
        track_ids, new = self._ensure_avatars(people, gen)
        avatars = [self.avatars[t] for t in track_ids]
        bodies = frame_bodies(self.body_model, people, track_ids, cfg.avatar.deformer.hip_angle, device=self.device)
        views = build_views(frames, cameras, device=self.device)
        self._init_fields(track_ids, new, people, views, bodies)
        for p, avatar in enumerate(avatars):
            avatar.init_occupancy([frame[p] for frame in bodies], per_frame=True)
        params = [q for a in avatars for q in a.field.parameters()]
        optimizer = torch.optim.Adam(params, lr=cfg.lr, betas=cfg.adam_betas, eps=cfg.adam_eps,
                                     fused=params[0].device.type in ("cpu", "cuda"))
        background = torch.tensor(cfg.renderer.background, device=self.device)
        elapsed, step, terms = time.perf_counter() - setup_start, 0, {}  # set-up counts as training time
        bar = tqdm(total=cfg.iterations, disable=not progress, desc="avatars", leave=False)
        for step in range(1, cfg.iterations + 1):
            start = time.perf_counter()
            done = step / cfg.iterations
            if cfg.time_limit_s:
                done = max(done, elapsed / cfg.time_limit_s)
            for group in optimizer.param_groups:  # polynomial decay over steps or the time budget
                group["lr"] = cfg.lr * polynomial_decay(done, 1.0, cfg.decay_power)
            optimizer.zero_grad(set_to_none=True)
            total, terms = self._step_loss(views, bodies, avatars, background, gen)
            total.backward()
            optimizer.step()
            if step == cfg.occupancy_warmup or (step > cfg.occupancy_warmup and step % cfg.occupancy_update_every == 0):
                for p, avatar in enumerate(avatars):
                    avatar.update_occupancy([frame[p] for frame in bodies], gen)
            elapsed += time.perf_counter() - start
            bar.update(1)
            bar.set_postfix(loss=f"{terms['total']:.4f}", rgb=f"{terms['rgb']:.4f}")
            if callback is not None:
                callback(step, elapsed)
            if cfg.time_limit_s is not None and elapsed >= cfg.time_limit_s:
                logger.info("avatar fit: time limit %.0f s reached at step %d", cfg.time_limit_s, step)
                break
        bar.close()
        return AvatarFitStats(step, elapsed, terms)

    def _step_loss(self, views, bodies, avatars, background, gen) -> tuple[torch.Tensor, dict[str, float]]:
        cfg, w = self.config, self.config.losses
        num_people = len(avatars)
        total = torch.zeros((), device=self.device)
        terms: dict[str, float] = {}
        for _ in range(cfg.views_per_step):
            view = views[int(torch.randint(len(views), (1,), generator=gen))]
            pix = torch.cat([sample_patches(view, cfg.patches_per_person * num_people, cfg.patch_size, gen),
                             sample_box_pixels(view, cfg.box_rays, gen)])
            out = self.renderer.render(view.origins[pix], view.directions[pix], avatars, bodies[view.frame],
                                       background=background, jitter=True, generator=gen)
            mask = view.mask[pix]
            target = view.rgb[pix] * mask[:, None] + background * (1.0 - mask[:, None])
            parts = {
                "rgb": w.rgb * losses.huber_rgb(out.rgb, target),
                "opacity": w.opacity * losses.opacity_loss(out.opacity, mask, w.opacity_kind),
                "layer": w.layer * losses.layer_entropy(out.person_opacity),
                "hard_alpha": w.hard_surface_alpha * losses.hard_surface(out.opacity.clamp(0.0, 1.0)),
                "hard_weights": w.hard_surface_weights * losses.hard_surface(out.samples.weights.clamp(0.0, 1.0)),
            }
            if w.density_outside > 0:
                parts["outside"] = w.density_outside * self._outside_density(avatars, bodies[view.frame], gen)
            for k, v in parts.items():
                total = total + v / cfg.views_per_step
                terms[k] = terms.get(k, 0.0) + float(v.detach()) / cfg.views_per_step
        terms["total"] = float(total.detach())
        return total, terms

    def _outside_density(self, avatars, bodies, gen) -> torch.Tensor:
        """Density at random near-body points that the occupancy grid calls empty."""
        count = self.config.losses.density_outside_points
        values = []
        for avatar, body in zip(avatars, bodies):
            grid = avatar.occupancy
            empty = torch.nonzero((grid.support & ~grid.occupied).reshape(-1), as_tuple=True)[0]
            if empty.numel() == 0:
                continue
            cells = empty[torch.randint(empty.numel(), (count,), generator=gen)]
            centers = grid.cell_center(cells)
            pts = centers + (torch.rand(count, 3, generator=gen).to(centers.device) - 0.5) * grid.cell_size
            last_row = torch.tensor([[0.0, 0, 0, 1]], device=body.root_from_world.device)
            root_to_world = torch.linalg.inv(torch.cat([body.root_from_world, last_row]))[:3]
            world = pts @ root_to_world[:, :3].T + root_to_world[:, 3]
            sigma, _, _ = avatar.query(world, body, skip_empty=False, with_color=False)
            values.append(sigma)
        if not values:
            return torch.zeros((), device=self.device)
        return losses.density_outside(torch.cat(values))
