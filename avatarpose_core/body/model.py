"""The SMPL-format body model every stage poses: `load_body_model` and `BodyModel`.

Parameters live in an `smplx.SMPL` module built from a plain data struct (smplx's own file loading
always unpickles, see docs); the forward pass is `lbs.skin_with_transforms`, the same maths as smplx
plus the per-joint transforms that avatars need.
"""
from __future__ import annotations

import contextlib
import io
import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import smplx
import torch
from torch import Tensor

from .errors import BodyModelError
from .joint_sets import get_joint_set
from .keypoint_regressors import SMPL_NUM_VERTICES, compose_joint_set_regressors, smpl_topology_landmarks
from .lbs import shaped_vertices, skin_with_transforms
from .model_file import OPEN_MODEL_PATH, REGRESSOR_PREFIX, read_model_arrays, read_regressor_file

logger = logging.getLogger(__name__)

NUM_BETAS = 10
NUM_BODY_JOINTS = 23


@dataclass
class BodyOutput:
    """A posed batch. vertices (B,V,3); joints (B,24,3); joint_transforms (B,24,4,4) rest -> posed."""

    vertices: Tensor
    joints: Tensor
    joint_transforms: Tensor


class BodyModel(torch.nn.Module):
    """SMPL-format body: shape (betas), pose (axis-angle per joint) and translation -> mesh and joints.

    Holds no optimisable parameters itself: everything posed is an argument, so gradients flow to
    whatever the caller optimises. Move it with `.to(device)` like any module.
    """

    def __init__(self, arrays: dict, *, keypoint_regressors: dict[str, np.ndarray], dtype: torch.dtype,
                 source: str) -> None:
        super().__init__()
        num_vertices = arrays["v_template"].shape[0]
        vertex_ids = arrays.get("vertex_ids")
        if vertex_ids is None and num_vertices != SMPL_NUM_VERTICES:
            raise BodyModelError(f"{source}: a non-SMPL mesh needs 'vertex_ids' for smplx's extra joints")
        struct = smplx.utils.Struct(**{k: v for k, v in arrays.items() if not k.startswith(REGRESSOR_PREFIX)})
        with contextlib.redirect_stdout(io.StringIO()):  # smplx prints a warning for 10-beta models
            self.smpl = smplx.SMPL(
                model_path=source, data_struct=struct, num_betas=NUM_BETAS, dtype=dtype, vertex_ids=vertex_ids,
                create_betas=False, create_global_orient=False, create_body_pose=False, create_transl=False,
            )
        self.model_id: str = arrays["model_id"]
        self.source = source
        self.has_pose_correctives = bool(np.any(arrays["posedirs"]))
        self.register_buffer("faces", self.smpl.faces_tensor.clone())
        for name, regressor in keypoint_regressors.items():
            self.register_buffer(REGRESSOR_PREFIX + name, torch.as_tensor(regressor, dtype=dtype))
        self.joint_set_names = ("smpl24", *sorted(keypoint_regressors))

    # Views of the smplx buffers, so they follow .to(device) with it.
    @property
    def v_template(self) -> Tensor:
        """(V, 3) mean rest shape."""
        return self.smpl.v_template

    @property
    def lbs_weights(self) -> Tensor:
        """(V, 24) skinning weights, rows sum to one."""
        return self.smpl.lbs_weights

    @property
    def parents(self) -> Tensor:
        """(24,) long, parents[0] = -1."""
        return self.smpl.parents

    @property
    def shapedirs(self) -> Tensor:
        """(V, 3, num_betas) shape basis."""
        return self.smpl.shapedirs

    @property
    def J_regressor(self) -> Tensor:
        """(24, V) rest joints from rest vertices."""
        return self.smpl.J_regressor

    @property
    def num_betas(self) -> int:
        return self.smpl.num_betas

    @property
    def num_vertices(self) -> int:
        return self.smpl.v_template.shape[0]

    def rest_vertices(self, betas: Tensor) -> Tensor:
        """(B, 10) betas -> (B, V, 3) shaped vertices in the zero pose."""
        return shaped_vertices(betas, self.v_template, self.shapedirs)

    def rest_joints(self, betas: Tensor) -> Tensor:
        """(B, 10) betas -> (B, 24, 3) joints in the zero pose."""
        return torch.matmul(self.J_regressor, self.rest_vertices(betas))

    def forward(self, betas: Tensor, global_orient: Tensor, body_pose: Tensor, transl: Tensor) -> BodyOutput:
        """Pose a batch.

        Args:
            betas: (B, 10) or (1, 10); global_orient: (B, 3); body_pose: (B, 69); transl: (B, 3).
        Returns:
            BodyOutput in the model's frame moved by global_orient and transl.
        """
        batch = global_orient.shape[0]
        if betas.shape[-1] != self.num_betas or body_pose.shape[-1] != 3 * NUM_BODY_JOINTS:
            raise BodyModelError(
                f"{self.model_id}: expected betas (B,{self.num_betas}) and body_pose (B,69), got "
                f"{tuple(betas.shape)} and {tuple(body_pose.shape)}")
        # A model without pose correctives skips the (B,207) x (207,3V) product.
        posedirs = self.smpl.posedirs if self.has_pose_correctives else self.smpl.posedirs[:0]
        vertices, joints, transforms = skin_with_transforms(
            betas.expand(batch, -1) if betas.shape[0] == 1 else betas,
            torch.cat([global_orient, body_pose], dim=-1),
            transl,
            self.v_template, self.shapedirs, posedirs, self.J_regressor, self.parents, self.lbs_weights,
        )
        return BodyOutput(vertices=vertices, joints=joints, joint_transforms=transforms)

    def keypoints(self, vertices: Tensor, joints: Tensor, joint_set: str) -> Tensor:
        """Keypoints (B, J, 3) of `joint_set` for posed `vertices` (B, V, 3) and `joints` (B, 24, 3)."""
        get_joint_set(joint_set)  # unknown names fail here
        if joint_set == "smpl24":
            return joints
        regressor = getattr(self, REGRESSOR_PREFIX + joint_set, None)
        if regressor is None:
            raise BodyModelError(f"{self.source}: no keypoint regressor for joint set {joint_set!r}")
        return torch.matmul(regressor, vertices)


def _keypoint_regressors(arrays: dict, regressor_path: str | Path | None, source: str) -> dict[str, np.ndarray]:
    num_vertices = arrays["v_template"].shape[0]
    regressors = {k[len(REGRESSOR_PREFIX):]: v for k, v in arrays.items() if k.startswith(REGRESSOR_PREFIX)}
    if not regressors and num_vertices == SMPL_NUM_VERTICES:
        logger.info("%s: keypoint regressors from the documented SMPL vertex-id mapping", source)
        regressors = compose_joint_set_regressors(smpl_topology_landmarks(arrays["J_regressor"]),
                                                  arrays["J_regressor"])
    if regressor_path is not None:
        regressors.update(read_regressor_file(regressor_path, num_vertices))
    if not regressors:
        logger.warning("%s: no keypoint regressors; only joint set smpl24 is available", source)
    return regressors


def load_body_model(path: str | Path | None = None, *, device: str | torch.device = "cpu",
                    dtype: torch.dtype = torch.float32,
                    keypoint_regressors: str | Path | None = None) -> BodyModel:
    """Load a body model: the bundled open model (`path=None`) or a real SMPL `.npz` / `.pkl`.

    Args:
        path: model file; `.pkl` files go through the restricted unpickler (no chumpy needed).
        keypoint_regressors: optional `.npz` of `regressor_<joint set>` arrays (J, V) overriding the
            model's own (for real SMPL, e.g. your J_regressor_body25).
    Raises:
        BodyModelError: unreadable, refused or inconsistent file, naming it.
    """
    source = str(path if path is not None else OPEN_MODEL_PATH)
    arrays = read_model_arrays(source)
    if arrays["model_id"] == "smpl" and arrays["v_template"].shape[0] == SMPL_NUM_VERTICES:
        arrays.setdefault("vertex_ids", smplx.vertex_ids.vertex_ids["smplh"])
    model = BodyModel(arrays, keypoint_regressors=_keypoint_regressors(arrays, keypoint_regressors, source),
                      dtype=dtype, source=source)
    logger.debug("loaded body model %s (%d vertices) from %s", model.model_id, model.num_vertices, source)
    return model.to(device)


__all__ = ["BodyModel", "BodyOutput", "load_body_model"]
