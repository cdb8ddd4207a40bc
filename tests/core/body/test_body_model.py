"""The bundled open body model: SMPL conventions, skinning consistency, shape space, mesh quality."""
from __future__ import annotations

import numpy as np
import pytest
import torch
import trimesh

from avatarpose_core.body import BodyModelError, load_body_model
from avatarpose_core.body.joint_sets import SMPL24_NAMES, SMPL24_PARENTS
from avatarpose_core.body.lbs import skin_points


@pytest.fixture(scope="module")
def body():
    return load_body_model()


def _zeros(batch: int):
    return torch.zeros(batch, 10), torch.zeros(batch, 3), torch.zeros(batch, 69), torch.zeros(batch, 3)


def test_open_model_is_smpl_shaped_but_not_smpl_topology(body):
    out = body(*_zeros(2))
    assert out.joints.shape == (2, 24, 3)
    assert out.joint_transforms.shape == (2, 24, 4, 4)
    assert body.model_id == "avatarpose_open_v1"
    assert body.num_betas == 10
    assert body.num_vertices != 6890  # code assuming real SMPL vertex ids must fail loudly
    assert out.vertices.shape == (2, body.num_vertices, 3)
    assert body.parents.tolist() == [-1, *SMPL24_PARENTS[1:]]
    assert torch.allclose(body.lbs_weights.sum(1), torch.ones(body.num_vertices), atol=1e-5)
    assert (body.lbs_weights >= 0).all()
    assert not list(body.parameters())  # everything posed is an argument: optimisers own the parameters


def test_canonical_axes_are_smpl(body):
    joints = body(*_zeros(1)).joints[0]
    idx = SMPL24_NAMES.index
    assert joints[idx("left_hip"), 0] > 0.05 and joints[idx("right_hip"), 0] < -0.05
    assert joints[idx("left_wrist"), 0] > 0.5  # T-pose: arms straight along +-x
    assert joints[idx("head"), 1] > joints[idx("pelvis"), 1] + 0.4  # Y up
    vertices = body(*_zeros(1)).vertices[0]
    nose_side = vertices[vertices[:, 1] > joints[idx("head"), 1]]
    assert nose_side[:, 2].max() > -nose_side[:, 2].min()  # the face looks to +Z


@pytest.mark.parametrize("side,sign", [("left", -1.0), ("right", 1.0)])
def test_elbow_flexion_moves_wrist_forward(body, side, sign):
    """As in SMPL: bending the left elbow is a negative rotation about y, the right one positive."""
    betas, orient, pose, transl = _zeros(1)
    elbow, wrist = SMPL24_NAMES.index(f"{side}_elbow"), SMPL24_NAMES.index(f"{side}_wrist")
    rest = body(betas, orient, pose, transl).joints[0, wrist]
    pose[0, 3 * (elbow - 1) + 1] = sign * 1.4
    bent = body(betas, orient, pose, transl).joints[0, wrist]
    assert bent[2] - rest[2] > 0.15
    assert abs(bent[1] - rest[1]) < 0.02


def test_beta0_changes_height_monotonically(body):
    betas = torch.zeros(9, 10)
    betas[:, 0] = torch.linspace(-2, 2, 9)
    heights = body.rest_vertices(betas)[..., 1].amax(1) - body.rest_vertices(betas)[..., 1].amin(1)
    assert (heights.diff() > 0).all()
    assert 1.3 < heights[0] < heights[4] < heights[-1] < 2.1
    assert 1.55 < heights[4] < 1.85  # the mean adult


def test_mesh_is_watertight_genus_zero_for_any_shape(body):
    betas = torch.tensor([[0.0] * 10, [2.5, -2, 2, -1.5, 1, 0, 0, 0, 0, 0]])
    for vertices in body.rest_vertices(betas):
        mesh = trimesh.Trimesh(vertices.numpy(), body.faces.numpy(), process=False)
        assert mesh.is_watertight and mesh.is_winding_consistent
        assert mesh.euler_number == 2
        assert mesh.volume > 0.03  # outward normals, a human-sized volume (m^3)


def _random_params(batch: int, seed: int = 0):
    g = torch.Generator().manual_seed(seed)
    return (torch.randn(batch, 10, generator=g), 0.5 * torch.randn(batch, 3, generator=g),
            0.3 * torch.randn(batch, 69, generator=g), torch.randn(batch, 3, generator=g))


def test_forward_matches_smplx_and_joint_transforms_reproduce_vertices(body):
    betas, orient, pose, transl = _random_params(3)
    out = body(betas, orient, pose, transl)
    ref = body.smpl(betas=betas, global_orient=orient, body_pose=pose, transl=transl)
    assert torch.allclose(out.vertices, ref.vertices, atol=1e-5)
    assert torch.allclose(out.joints, ref.joints[:, :24], atol=1e-5)
    skinned = skin_points(body.rest_vertices(betas), body.lbs_weights, out.joint_transforms)
    assert torch.allclose(skinned, out.vertices, atol=1e-5)
    # each joint's transform moves its rest position to its posed position
    rest_joints = torch.nn.functional.pad(body.rest_joints(betas), (0, 1), value=1.0)
    moved = torch.einsum("bjik,bjk->bji", out.joint_transforms, rest_joints)[..., :3]
    assert torch.allclose(moved, out.joints, atol=1e-5)


def test_differentiable_in_every_parameter_and_batched(body):
    params = [p.requires_grad_() for p in _random_params(4, seed=1)]
    out = body(*params)
    (out.vertices.square().sum() + out.joint_transforms.sum()).backward()
    for p in params:
        assert p.grad is not None and torch.isfinite(p.grad).all() and p.grad.abs().sum() > 0
    single = body(*[p[1:2].detach() for p in params])
    assert torch.allclose(single.vertices[0], out.vertices[1].detach(), atol=1e-5)


def test_shared_betas_broadcast_over_batch(body):
    betas, orient, pose, transl = _random_params(3)
    out = body(betas[:1], orient, pose, transl)
    full = body(betas[:1].expand(3, -1), orient, pose, transl)
    assert torch.allclose(out.vertices, full.vertices)


def test_bad_parameter_shapes_are_refused(body):
    betas, orient, pose, transl = _zeros(1)
    with pytest.raises(BodyModelError, match="body_pose"):
        body(betas, orient, pose[:, :63], transl)


def test_float64_model(body):
    body64 = load_body_model(dtype=torch.float64)
    params = [p.double() for p in _random_params(2)]
    out = body64(*params)
    assert out.vertices.dtype == torch.float64
    assert np.allclose(out.vertices.numpy(), body(*[p.float() for p in params]).vertices.numpy(), atol=1e-4)


def test_regressors_are_convex_combinations_of_vertices(body):
    """Joints and keypoints stay inside the body's local hull whatever the pose: rows >= 0, summing to 1."""
    for name in ("J_regressor", *(f"regressor_{s}" for s in body.joint_set_names if s != "smpl24")):
        rows = getattr(body, name)
        assert (rows >= 0).all(), name
        assert torch.allclose(rows.sum(1), torch.ones(rows.shape[0]), atol=1e-4), name
