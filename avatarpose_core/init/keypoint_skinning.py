"""Posed keypoints of a body model without skinning its mesh: the fast path of the SMPL fits.

A keypoint regressed from the mesh is linear in the vertices, and each vertex is a blend of 24 rigid
transforms, so keypoint j = sum_k A_k [m_jk; h_jk] where m_jk = sum_v R_jv w_vk v_v (linear in betas) and
h_jk = sum_v R_jv w_vk. Precomputing m and h through the model's own `keypoints` (a linear map) costs one
pass; afterwards a forward pass is 24 x J work per body instead of 24 x V. Exact for a model without pose
correctives (the bundled open model); with real SMPL it leaves out the pose blend shapes (millimetres).
"""
from __future__ import annotations

import torch
from smplx.lbs import batch_rigid_transform, batch_rodrigues
from torch import Tensor

from avatarpose_core.init.errors import InitError


class KeypointSkinner(torch.nn.Module):
    """Keypoints (B, J, 3) of `joint_set` from SMPL parameters, differentiably."""

    def __init__(self, model, joint_set: str) -> None:
        super().__init__()
        if joint_set == "smpl24":
            raise InitError("KeypointSkinner needs a mesh-regressed joint set, not smpl24")
        self.model = model
        self.joint_set = joint_set
        w = model.lbs_weights                                                   # (V, K)
        K = w.shape[1]
        nb = model.num_betas
        zeros_j = torch.zeros(1, K, 3, dtype=w.dtype, device=w.device)
        with torch.no_grad():
            def regress(vertex_sets: Tensor) -> Tensor:                       # (N, V, 3) -> (N, J, 3)
                return model.keypoints(vertex_sets, zeros_j.expand(len(vertex_sets), -1, -1), joint_set)
            wt = w.T[:, :, None]                                                # (K, V, 1)
            m0 = regress(wt * model.v_template[None])                           # (K, J, 3)
            dirs = model.shapedirs.permute(2, 0, 1)                             # (nb, V, 3)
            md = regress((wt[:, None] * dirs[None]).reshape(K * nb, -1, 3)).reshape(K, nb, -1, 3)
            h = regress(wt.expand(-1, -1, 3))[..., 0]                           # (K, J)
            eye = torch.eye(nb + 1, nb, dtype=w.dtype, device=w.device)         # zero row last
            rj = model.rest_joints(eye)                                         # rest joints are linear too
            j0, jd = rj[-1], rj[:-1] - rj[-1:]                                  # (K, 3), (nb, K, 3)
        self.register_buffer("m0", m0.permute(1, 0, 2).contiguous())            # (J, K, 3)
        self.register_buffer("md", md.permute(2, 0, 1, 3).contiguous())         # (J, K, nb, 3)
        self.register_buffer("h", h.T.contiguous())                             # (J, K)
        self.register_buffer("j0", j0)
        self.register_buffer("jd", jd)

    def forward(self, betas: Tensor, global_orient: Tensor, body_pose: Tensor, transl: Tensor) -> Tensor:
        """betas (B, 10) or (1, 10), global_orient (B, 3), body_pose (B, 69), transl (B, 3) -> (B, J, 3)."""
        batch = global_orient.shape[0]
        betas = betas.expand(batch, -1) if betas.shape[0] == 1 else betas
        rest = self.j0[None] + torch.einsum("ckd,bc->bkd", self.jd, betas)        # (B, K, 3)
        rot = batch_rodrigues(torch.cat([global_orient, body_pose], -1).reshape(-1, 3)).reshape(batch, -1, 3, 3)
        _, A = batch_rigid_transform(rot, rest, self.model.parents, dtype=rot.dtype)   # (B, K, 4, 4)
        m = self.m0[None] + torch.einsum("jkcd,bc->bjkd", self.md, betas)              # (B, J, K, 3)
        posed = torch.einsum("bkde,bjke->bjd", A[..., :3, :3], m) + torch.einsum("bkd,jk->bjd", A[..., :3, 3],
                                                                                  self.h)
        return posed + transl[:, None]
