"""The pose parameterisation that refinement optimises (AvatarPose, sec. 3.3).

body_pose = pose0 + MLP_p(pose0): one small MLP per person, shared over the frames of the window, so a
correction learned where the images are clear carries over to similar poses where they are not (the last
layer starts near zero: the initial poses come out unchanged). Root orientation and translation get
per-frame additive deltas; the shape a delta shared by all frames of the person.
"""
from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from avatarpose_core.refine.config import PoseOptimConfig


@dataclass
class PoseTensors:
    """SMPL parameters of a window, [frame, person] first: betas (F, P, K), global_orient (F, P, 3),
    body_pose (F, P, 69), transl (F, P, 3)."""

    betas: torch.Tensor
    global_orient: torch.Tensor
    body_pose: torch.Tensor
    transl: torch.Tensor

    def frame(self, f: int) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        """The (P, ...) parameters of frame f, in `pose_bodies` order."""
        return self.betas[f], self.global_orient[f], self.body_pose[f], self.transl[f]

    def detach(self) -> "PoseTensors":
        return PoseTensors(*(t.detach() for t in (self.betas, self.global_orient, self.body_pose, self.transl)))


def pose_mlp(size: int, hidden: int, layers: int = 3, last_scale: float = 1e-4,
             generator: torch.Generator | None = None) -> nn.Sequential:
    """size -> hidden x layers -> size with ReLU, the last layer near zero (release: 69-128-128-128-69)."""
    dims = [size] + [hidden] * layers
    modules: list[nn.Module] = []
    for a, b in zip(dims[:-1], dims[1:]):
        modules += [nn.Linear(a, b), nn.ReLU()]
    last = nn.Linear(hidden, size)
    with torch.no_grad():
        for m in modules:
            if isinstance(m, nn.Linear):  # torch's default init, drawn from our generator (deterministic)
                bound = 1.0 / m.in_features ** 0.5
                m.weight.uniform_(-bound, bound, generator=generator)
                m.bias.uniform_(-bound, bound, generator=generator)
        last.weight.uniform_(-last_scale, last_scale, generator=generator)
        last.bias.zero_()
    return nn.Sequential(*modules, last)


class PoseParameters(nn.Module):
    """Trainable pose of every person in every frame of a window.

    Args:
        betas0 (P, K), global_orient0 (F, P, 3), body_pose0 (F, P, D), transl0 (F, P, 3): the initial
            parameters (float32, on the device to optimise on).
        config: MLP width and learning rates.
    """

    def __init__(self, betas0: torch.Tensor, global_orient0: torch.Tensor, body_pose0: torch.Tensor,
                 transl0: torch.Tensor, config: PoseOptimConfig = PoseOptimConfig(),
                 generator: torch.Generator | None = None):
        super().__init__()
        frames, people, size = body_pose0.shape
        self.config = config
        self.register_buffer("betas0", betas0.detach().clone())
        self.register_buffer("global_orient0", global_orient0.detach().clone())
        self.register_buffer("body_pose0", body_pose0.detach().clone())
        self.register_buffer("transl0", transl0.detach().clone())
        self.mlps = nn.ModuleList([pose_mlp(size, config.hidden, generator=generator) for _ in range(people)])
        self.mlps.to(body_pose0.device)
        self.root_delta = nn.Parameter(torch.zeros_like(global_orient0))
        self.transl_delta = nn.Parameter(torch.zeros_like(transl0))
        self.shape_delta = nn.Parameter(torch.zeros_like(betas0))
        self.pose_delta = nn.Parameter(torch.zeros_like(body_pose0))   # per-frame residual (lr_pose, off by default)

    @property
    def num_frames(self) -> int:
        return self.body_pose0.shape[0]

    @property
    def num_people(self) -> int:
        return self.body_pose0.shape[1]

    def forward(self) -> PoseTensors:
        delta = self.config.mlp_scale * torch.stack([mlp(self.body_pose0[:, p]) for p, mlp in enumerate(self.mlps)], 1)
        betas = (self.betas0 + self.shape_delta).unsqueeze(0).expand(self.num_frames, -1, -1)
        return PoseTensors(betas, self.global_orient0 + self.root_delta, self.body_pose0 + delta + self.pose_delta,
                           self.transl0 + self.transl_delta)

    def param_groups(self) -> list[dict]:
        """Adam parameter groups with the configured learning rates (their `base_lr` for the decay)."""
        cfg = self.config
        groups = [(list(self.mlps.parameters()), cfg.lr_mlp), ([self.root_delta], cfg.lr_root),
                  ([self.transl_delta], cfg.lr_transl), ([self.shape_delta], cfg.lr_shape),
                  ([self.pose_delta], cfg.lr_pose)]
        return [{"params": params, "lr": lr, "base_lr": lr} for params, lr in groups if lr > 0]
