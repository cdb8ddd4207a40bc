"""One pose block: the avatars frozen (or, in the joint ablation, trained too), the poses optimised so that
the layered rendering of all people explains the images and the union masks, with priors, temporal
smoothness and, where switched on, the symmetric collision term.

Every step renders `views_per_step` random (frame, camera) views at rays from `rays.sample_pose_rays`,
posing only the frames it renders (the body model runs on the whole window for the priors, which is
cheap); Adam with the polynomial decay (1 - k/K)^1.5 restarted per block, as the release.
"""
from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from typing import Sequence

import torch
from tqdm.auto import tqdm

from avatarpose_core.avatar import losses
from avatarpose_core.avatar.deformer import pose_bodies
from avatarpose_core.avatar.person import PersonAvatar
from avatarpose_core.avatar.renderer import LayeredRenderer
from avatarpose_core.avatar.trainer import polynomial_decay
from avatarpose_core.refine import priors
from avatarpose_core.refine.config import RefineConfig
from avatarpose_core.refine.keypoints import KeypointTargets, reprojection_term
from avatarpose_core.refine.parameters import PoseParameters, PoseTensors
from avatarpose_core.refine.rays import PoseView, sample_pose_rays

logger = logging.getLogger(__name__)


@dataclass
class BlockStats:
    """What one block did: kind ("avatar", "pose" or "joint"), steps, wall seconds, last loss terms."""

    kind: str
    steps: int
    seconds: float
    last_losses: dict[str, float]


def posed_frame(body_model, poses: PoseTensors, f: int, hip_angle: float):
    """Posed bodies (with gradients) of the people of frame f."""
    betas, go, bp, tr = poses.frame(f)
    num_betas = int(getattr(body_model, "num_betas", betas.shape[-1]))
    num_pose = 3 * (body_model.lbs_weights.shape[1] - 1)
    return pose_bodies(body_model, betas[:, :num_betas], go, bp[:, :num_pose], tr, hip_angle)


class PoseStage:
    """Optimises `PoseParameters` against the views through the frozen avatars."""

    def __init__(self, body_model, renderer: LayeredRenderer, config: RefineConfig,
                 keypoints: KeypointTargets | None = None):
        self.body_model = body_model
        self.renderer = renderer
        self.config = config
        self.keypoints = keypoints

    def prior_terms(self, params: PoseParameters, poses: PoseTensors) -> dict[str, torch.Tensor]:
        w = self.config.losses
        terms: dict[str, torch.Tensor] = {}
        if w.pose_reg > 0:
            terms["pose_reg"] = w.pose_reg * priors.pose_change(poses.body_pose, params.body_pose0)
        if w.angle_prior > 0:
            terms["angle_prior"] = w.angle_prior * priors.angle_prior(poses.body_pose)
        if w.smooth_velocity > 0 or w.smooth_acceleration > 0:
            vel, acc = priors.temporal_terms(poses.global_orient, poses.body_pose, poses.transl)
            terms["smooth"] = w.smooth_velocity * vel + w.smooth_acceleration * acc
        if w.keypoints > 0 and self.keypoints is not None:
            terms["keypoints"] = w.keypoints * reprojection_term(self.keypoints, poses)
        if w.shape_reg > 0:
            terms["shape_reg"] = w.shape_reg * params.shape_delta.pow(2).mean()
        return terms

    def image_terms(self, pv: PoseView, avatars: Sequence[PersonAvatar], bodies, collision: bool,
                    generator: torch.Generator) -> dict[str, torch.Tensor]:
        w, view = self.config.losses, pv.view
        pix = sample_pose_rays(pv, self.config.rays, generator)
        background = view.rgb.new_tensor(self.renderer.config.background)
        out = self.renderer.render(view.origins[pix], view.directions[pix], avatars, bodies,
                                   background=background, jitter=True, generator=generator)
        mask = view.mask[pix]
        terms: dict[str, torch.Tensor] = {}
        if w.rgb > 0:
            target = view.rgb[pix] * mask[:, None] + background * (1.0 - mask[:, None])
            terms["rgb"] = w.rgb * losses.huber_rgb(out.rgb, target)
        if w.silhouette > 0:
            terms["silhouette"] = w.silhouette * losses.opacity_loss(out.opacity, mask, "bce", floor=w.silhouette_floor)
        if collision and len(avatars) > 1:
            terms["collision"] = w.collision * losses.volume_collision_loss(
                avatars, bodies, self.config.rays.collision_points, generator=generator)
        return terms

    def run(self, params: PoseParameters, avatars: Sequence[PersonAvatar], views: Sequence[PoseView],
            collision: bool, generator: torch.Generator, train_fields: bool = False, field_lr: float = 1e-2,
            iterations: int | None = None, progress: bool = True) -> BlockStats:
        """One block of `iterations` (default: the config's) steps; `train_fields` also optimises the
        avatars' fields (the joint-optimisation ablation)."""
        cfg = self.config.pose
        iterations = cfg.iterations if iterations is None else iterations
        hip_angle = avatars[0].deformer.config.hip_angle
        groups = params.param_groups()
        if train_fields:
            field_params = [q for a in avatars for q in a.field.parameters()]
            groups.append({"params": field_params, "lr": field_lr, "base_lr": field_lr})
        optimizer = torch.optim.Adam(groups, betas=cfg.adam_betas, eps=1e-15)
        for avatar in avatars:
            avatar.requires_grad_(train_fields)
        start, step, terms = time.perf_counter(), 0, {}
        bar = tqdm(total=iterations, disable=not progress, desc="poses" if not train_fields else "joint", leave=False)
        try:
            for step in range(1, iterations + 1):
                done = step / iterations
                if cfg.time_limit_s:
                    done = max(done, (time.perf_counter() - start) / cfg.time_limit_s)
                for group in optimizer.param_groups:
                    group["lr"] = group["base_lr"] * polynomial_decay(done, 1.0, cfg.decay_power)
                optimizer.zero_grad(set_to_none=True)
                poses = params()
                picks = [views[int(i)] for i in torch.randint(len(views), (self.config.rays.views_per_step,),
                                                              generator=generator)]
                bodies = {f: posed_frame(self.body_model, poses, f, hip_angle)
                          for f in sorted({pv.view.frame for pv in picks})}
                parts: dict[str, torch.Tensor] = {}
                for pv in picks:
                    for k, v in self.image_terms(pv, avatars, bodies[pv.view.frame], collision, generator).items():
                        parts[k] = parts.get(k, 0.0) + v / len(picks)
                parts.update(self.prior_terms(params, poses))
                total = sum(parts.values())
                total.backward()
                optimizer.step()
                if train_fields and step % 50 == 0:
                    self._update_occupancy(params, avatars, hip_angle, generator)
                terms = {k: float(v.detach()) for k, v in parts.items()} | {"total": float(total.detach())}
                bar.update(1)
                bar.set_postfix(loss=f"{terms['total']:.4f}")
                if cfg.time_limit_s is not None and time.perf_counter() - start >= cfg.time_limit_s:
                    logger.info("pose block: time limit %.0f s reached at step %d", cfg.time_limit_s, step)
                    break
        finally:
            bar.close()
            for avatar in avatars:
                avatar.requires_grad_(True)
        return BlockStats("joint" if train_fields else "pose", step, time.perf_counter() - start, terms)

    @torch.no_grad()
    def _update_occupancy(self, params: PoseParameters, avatars, hip_angle: float, generator) -> None:
        poses = params().detach()
        frames = [posed_frame(self.body_model, poses, f, hip_angle) for f in range(params.num_frames)]
        for p, avatar in enumerate(avatars):
            bodies = [frame[p] for frame in frames]
            avatar.init_occupancy(bodies)
            avatar.update_occupancy(bodies, generator)
