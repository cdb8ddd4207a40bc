"""Avatar-guided pose refinement of a window (AvatarPose): the `Refiner` contract.

    refiner = Refiner(body_model, RefineConfig.preset("cpu_fast"))
    result = refiner.refine(frames, init_people, avatars=kept)      # kept: track id -> PersonAvatar
    result.people, result.avatars, result.stats

Alternating (the paper): an avatar block learns each person's avatar from the current poses (fresh
avatars start from the body mesh; kept ones are warm-started), then a pose block refines the poses
through the frozen avatars; N rounds, the collision term on in the configured pose blocks. "joint" mode
(the paper's ablation): after the first avatar block, fields and poses are optimised together for as
many steps as all pose blocks. Only people with an SMPL fit present in every frame of the window are
refined; anyone else passes through unchanged (counted in the stats, warned once).
"""
from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field, replace
from typing import Sequence

import numpy as np
import torch

from avatarpose_core.avatar.person import PersonAvatar
from avatarpose_core.avatar.renderer import LayeredRenderer
from avatarpose_core.avatar.trainer import AvatarTrainer, model_device
from avatarpose_core.avatar.views import build_views
from avatarpose_core.capture import MultiViewFrame
from avatarpose_core.people import PeopleFrame, PersonPose
from avatarpose_core.refine.config import RefineConfig
from avatarpose_core.refine.errors import RefineError
from avatarpose_core.refine.keypoints import match_targets
from avatarpose_core.refine.parameters import PoseParameters, PoseTensors
from avatarpose_core.refine.pose_stage import BlockStats, PoseStage, posed_frame
from avatarpose_core.refine.rays import pose_views

logger = logging.getLogger(__name__)


@dataclass
class RefineStats:
    """Per window: wall seconds, the blocks run, refined and passed-through track ids (with the reason),
    and how far the refinement moved the joints (mean over people and frames, millimetres)."""

    seconds: float = 0.0
    blocks: list[BlockStats] = field(default_factory=list)
    refined: list[int] = field(default_factory=list)
    skipped: dict[int, str] = field(default_factory=dict)
    mean_shift_mm: float = 0.0

    def seconds_by_kind(self) -> dict[str, float]:
        out: dict[str, float] = {}
        for block in self.blocks:
            out[block.kind] = out.get(block.kind, 0.0) + block.seconds
        return out


@dataclass
class RefineResult:
    """Refined people (one PeopleFrame per input frame), the avatars by track id, the statistics."""

    people: list[PeopleFrame]
    avatars: dict[int, PersonAvatar]
    stats: RefineStats


def has_smpl_fit(person: PersonPose) -> bool:
    """An init person without an SMPL fit (the `joints` preset) carries all-zero parameters."""
    return bool(np.any(person.body_pose) or np.any(person.global_orient) or np.any(person.betas))


def refinable_tracks(people: Sequence[PeopleFrame]) -> tuple[list[int], dict[int, str]]:
    """Track ids present with an SMPL fit in every frame, and the others with the reason."""
    seen = sorted({p.track_id for frame in people for p in frame.people})
    keep, skipped = [], {}
    for tid in seen:
        mine = [frame.get(tid) for frame in people]
        if any(p is None for p in mine):
            skipped[tid] = f"in {sum(p is not None for p in mine)} of {len(people)} frames of the window"
        elif not all(has_smpl_fit(p) for p in mine):
            skipped[tid] = "no SMPL fit (the init preset skips it)"
        else:
            keep.append(tid)
    return keep, skipped


class Refiner:
    """Refines the SMPL parameters of the people of a window against its images and union masks."""

    def __init__(self, body_model, config: RefineConfig | None = None):
        self.body_model = body_model
        self.config = config if config is not None else RefineConfig.preset("cpu_fast")
        self.device = model_device(body_model)
        self.renderer = LayeredRenderer(self.config.first_avatar.renderer)

    # -- conversions ---------------------------------------------------------------------------------
    def _initial_tensors(self, people: Sequence[PeopleFrame], tracks: list[int]):
        def stack(attr: str) -> torch.Tensor:
            values = [[getattr(frame.get(t), attr) for t in tracks] for frame in people]
            return torch.as_tensor(np.asarray(values), dtype=torch.float32, device=self.device)
        betas = stack("betas").mean(0)   # one shape per person over the window
        return betas, stack("global_orient"), stack("body_pose"), stack("transl")

    @torch.no_grad()
    def _people_frames(self, poses: PoseTensors, people: Sequence[PeopleFrame], tracks: list[int],
                       skipped: dict[int, str]) -> list[PeopleFrame]:
        model_id = str(getattr(self.body_model, "model_id", ""))
        out = []
        for f, frame in enumerate(people):
            betas, go, bp, tr = poses.frame(f)
            num_betas = int(getattr(self.body_model, "num_betas", betas.shape[-1]))
            body = self.body_model(betas=betas[:, :num_betas], global_orient=go, body_pose=bp, transl=tr)
            refined = []
            for p, tid in enumerate(tracks):
                old = frame.get(tid)
                if old.joint_set == "smpl24":
                    joints = body.joints[p]
                else:
                    joints = self.body_model.keypoints(body.vertices[p:p + 1], body.joints[p:p + 1], old.joint_set)[0]
                full_betas = np.array(old.betas, dtype=np.float64)
                full_betas[:num_betas] = betas[p, :num_betas].double().cpu().numpy()
                refined.append(PersonPose(tid, full_betas, go[p].double().cpu().numpy(), bp[p].double().cpu().numpy(),
                                          tr[p].double().cpu().numpy(), joints.double().cpu().numpy(), old.joint_set,
                                          old.confidence, model_id or old.body_model, old.joint_confidence))
            passed = [p for p in frame.people if p.track_id in skipped]
            out.append(PeopleFrame(frame.index, frame.stamp_ns, sorted(refined + passed, key=lambda q: q.track_id)))
        return out

    # -- blocks --------------------------------------------------------------------------------------
    def _avatar_block(self, avatars: dict[int, PersonAvatar], frames, people_frames, tracks, block: int,
                      progress: bool) -> BlockStats:
        fresh = any(t not in avatars for t in tracks)
        base = self.config.first_avatar if fresh else self.config.later_avatar
        trainer = AvatarTrainer(self.body_model, replace(base, seed=self.config.seed + block),
                                avatars={t: avatars[t] for t in tracks if t in avatars})
        only = [PeopleFrame(pf.index, pf.stamp_ns, [p for p in pf.people if p.track_id in tracks])
                for pf in people_frames]
        stats = trainer.fit(frames, only, progress=progress)
        avatars.update(trainer.avatars)
        return BlockStats("avatar", stats.steps, stats.seconds, stats.last_losses)

    def refine(self, frames: Sequence[MultiViewFrame], people: Sequence[PeopleFrame],
               avatars: dict[int, PersonAvatar] | None = None, progress: bool = True) -> RefineResult:
        """See `_refine`; runs under torch's global RNG seeded with the config's seed (restored afterwards),
        since module initialisers (the fields' MLPs) draw from it: same seed, same avatars and poses."""
        devices = [self.device] if self.device.type == "cuda" else []
        with torch.random.fork_rng(devices=devices):
            torch.manual_seed(self.config.seed)
            return self._refine(frames, people, avatars, progress)

    def _refine(self, frames: Sequence[MultiViewFrame], people: Sequence[PeopleFrame],
                avatars: dict[int, PersonAvatar] | None, progress: bool) -> RefineResult:
        """Refine the people of a window.

        Args:
            frames: the window's multi-view frames, each view with an image and a union mask.
            people: the init stage's people of the same frames (same order and indices).
            avatars: avatars kept from earlier windows by track id (warm-started, updated in place).
        Returns:
            RefineResult (people refined where possible, the others passed through).
        Raises:
            RefineError: frames and people do not match; AvatarError: a view lacks its image or mask.
        """
        start = time.perf_counter()
        if len(frames) != len(people) or not frames:
            raise RefineError(f"refine: {len(frames)} frames but {len(people)} people frames")
        for frame, pf in zip(frames, people):
            if frame.index != pf.index:
                raise RefineError(f"refine: frame {frame.index} paired with people of frame {pf.index}")
        avatars = avatars if avatars is not None else {}
        tracks, skipped = refinable_tracks(people)
        stats = RefineStats(refined=list(tracks), skipped=skipped)
        for tid, why in skipped.items():
            logger.warning("refine: person %d passes through unrefined: %s", tid, why)
        if not tracks:
            stats.seconds = time.perf_counter() - start
            return RefineResult(list(people), avatars, stats)
        cfg = self.config
        generator = torch.Generator().manual_seed(cfg.seed)
        params = PoseParameters(*self._initial_tensors(people, tracks), cfg.pose, generator=generator)
        views = pose_views(build_views(frames, device=self.device), cfg.rays.edge_band_px)
        targets = match_targets(self.body_model, frames, params().detach()) if cfg.losses.keypoints > 0 else None
        stage = PoseStage(self.body_model, self.renderer, cfg, targets)
        current = self._people_frames(params().detach(), people, tracks, skipped)
        stats.blocks.append(self._avatar_block(avatars, frames, current, tracks, 0, progress))
        ordered = [avatars[t] for t in tracks]
        if cfg.mode == "joint":
            stats.blocks.append(stage.run(params, ordered, views, collision=cfg.losses.collision > 0,
                                          generator=generator, train_fields=True, field_lr=cfg.later_avatar.lr,
                                          iterations=cfg.rounds * cfg.pose.iterations, progress=progress))
        else:
            for block in range(cfg.rounds):
                if block > 0:
                    current = self._people_frames(params().detach(), people, tracks, skipped)
                    stats.blocks.append(self._avatar_block(avatars, frames, current, tracks, block, progress))
                stats.blocks.append(stage.run(params, ordered, views, collision=cfg.collision_on(block),
                                              generator=generator, progress=progress))
        refined = self._people_frames(params().detach(), people, tracks, skipped)
        shifts = [np.linalg.norm(a.joints - b.joints, axis=-1).mean() for fa, fb in zip(refined, people)
                  for a in fa.people for b in fb.people if a.track_id == b.track_id and a.track_id in tracks]
        stats.mean_shift_mm = float(1000.0 * np.nanmean(shifts)) if shifts else 0.0
        stats.seconds = time.perf_counter() - start
        return RefineResult(refined, avatars, stats)
