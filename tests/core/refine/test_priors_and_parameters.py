"""Pose priors, temporal terms and the pose parameterisation: each pulls the way a user relies on."""
from __future__ import annotations

import math

import pytest
import torch

from avatarpose_core.refine import PoseOptimConfig, PoseParameters, RefineConfig, RefineError
from avatarpose_core.refine import priors


def test_angle_prior_penalises_hyperextension_not_natural_bending():
    bent, hyper = torch.zeros(1, 69), torch.zeros(1, 69)
    # left elbow y (body pose 52) bends with negative angles, knees x (9, 12) with positive ones
    bent[0, 52], bent[0, 9], bent[0, 12], bent[0, 55] = -1.0, 1.0, 1.0, 1.0
    hyper[0, 52], hyper[0, 9], hyper[0, 12], hyper[0, 55] = 0.5, -0.5, -0.5, -0.5
    assert priors.angle_prior(hyper) > 5 * priors.angle_prior(bent)


def test_pose_change_is_zero_at_the_initial_pose_and_pulls_back():
    pose0 = torch.randn(4, 2, 69)
    assert float(priors.pose_change(pose0, pose0)) == 0.0
    moved = (pose0 + 0.1).requires_grad_(True)
    priors.pose_change(moved, pose0).backward()
    assert (moved.grad > 0).all()   # descending the gradient moves every angle back towards pose0


def test_temporal_terms_ignore_an_axis_angle_wrap_and_penalise_jitter():
    frames = 5
    axis = torch.tensor([0.0, 0.0, 1.0])
    # the same rotation of ~pi written both ways (theta and theta - 2 pi) in alternate frames
    angles = torch.tensor([3.1, 3.1 - 2 * math.pi, 3.1, 3.1 - 2 * math.pi, 3.1])
    root = (angles[:, None] * axis)[:, None, :]
    pose = torch.zeros(frames, 1, 69)
    transl = torch.zeros(frames, 1, 3)
    vel, acc = priors.temporal_terms(root, pose, transl)
    assert float(vel) < 1e-8 and float(acc) < 1e-8
    jitter = transl.clone()
    jitter[::2, 0, 0] = 0.02
    vel_j, acc_j = priors.temporal_terms(root, pose, jitter)
    assert float(vel_j) > 1e-4 and float(acc_j) > 1e-4


def test_parameters_start_at_the_initial_pose_with_the_release_groups():
    g = torch.Generator().manual_seed(0)
    betas0, go0, bp0, tr0 = torch.randn(2, 10), torch.randn(3, 2, 3), 0.3 * torch.randn(3, 2, 69), torch.randn(3, 2, 3)
    params = PoseParameters(betas0, go0, bp0, tr0, PoseOptimConfig(lr_mlp=1e-3, lr_root=1e-5), generator=g)
    out = params()
    assert torch.allclose(out.body_pose, bp0, atol=2e-3)       # the MLP's last layer starts near zero
    assert torch.equal(out.global_orient, go0) and torch.equal(out.transl, tr0)
    assert out.betas.shape == (3, 2, 10) and torch.equal(out.betas[1], betas0)
    lrs = sorted(group["lr"] for group in params.param_groups())
    assert lrs == [1e-5, 1e-5, 1e-5, 1e-3]                     # root, transl, shape deltas; the MLPs
    # one MLP per person, shared over frames: changing person 1's MLP leaves person 0 alone
    with torch.no_grad():
        params.mlps[1][-1].bias += 0.1
    again = params()
    assert torch.equal(again.body_pose[:, 0], out.body_pose[:, 0])
    assert torch.allclose(again.body_pose[:, 1] - out.body_pose[:, 1], torch.full((3, 69), 0.1), atol=1e-6)


def test_presets_ablations_and_bad_settings():
    base = RefineConfig.preset("cpu_fast")
    assert base.ablation("no_colour").losses.rgb == 0 and base.losses.rgb > 0
    assert base.ablation("no_silhouette").losses.silhouette == 0
    assert base.ablation("no_collision").losses.collision == 0
    assert base.ablation("joint").mode == "joint"
    assert RefineConfig.preset("gpu_quality").rounds == 4        # the release's N = 4 blocks
    with pytest.raises(RefineError, match="unknown refine preset"):
        RefineConfig.preset("nope")
    with pytest.raises(RefineError, match="unknown ablation"):
        base.ablation("no_everything")
    with pytest.raises(RefineError, match="mode"):
        RefineConfig(mode="sometimes")
