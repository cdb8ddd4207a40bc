"""Personalised avatars (AvatarPose): canonical hash-grid radiance field per person, posed by inverse
LBS, empty space skipped by a root-frame occupancy grid, all people composited by layered rendering.

Module map (one concept each): `encoding` (hash grid), `field` (density + colour MLPs), `deformer`
(inverse LBS, `pose_bodies`), `occupancy` (grid), `person` (one avatar = field + grid + deformer),
`sampler` (rays, boxes, stratified samples), `compositing` (pure volume-rendering maths), `renderer`
(`LayeredRenderer`), `losses`, `shape_init` (density from the body mesh), `views` (training data),
`trainer` (`AvatarTrainer`), `evaluation` (held-out metrics).

Pose refinement renders with gradients to the SMPL parameters:

    bodies = pose_bodies(body_model, betas, global_orient, body_pose, transl)   # tensors requiring grad
    out = LayeredRenderer(cfg).render(origins, directions, avatars, bodies)
    loss = huber_rgb(out.rgb, target) + collision_loss(out.samples, avatars, bodies)
"""
from avatarpose_core.avatar.deformer import DeformerConfig, InverseLBSDeformer, PosedBody, pose_bodies
from avatarpose_core.avatar.errors import AvatarError
from avatarpose_core.avatar.field import CanonicalField, FieldConfig
from avatarpose_core.avatar.occupancy import OccupancyConfig, OccupancyGrid
from avatarpose_core.avatar.person import AvatarConfig, PersonAvatar
from avatarpose_core.avatar.renderer import LayeredRenderer, RendererConfig, RenderOutput, RenderSamples
from avatarpose_core.avatar.sampler import SamplerConfig, camera_pixel_rays
from avatarpose_core.avatar.trainer import AvatarFitStats, AvatarLossWeights, AvatarTrainer, AvatarTrainerConfig

__all__ = [
    "AvatarConfig", "AvatarError", "AvatarFitStats", "AvatarLossWeights", "AvatarTrainer", "AvatarTrainerConfig",
    "CanonicalField", "DeformerConfig", "FieldConfig", "InverseLBSDeformer", "LayeredRenderer", "OccupancyConfig",
    "OccupancyGrid", "PersonAvatar", "PosedBody", "RenderOutput", "RenderSamples", "RendererConfig",
    "SamplerConfig", "camera_pixel_rays", "pose_bodies",
]
