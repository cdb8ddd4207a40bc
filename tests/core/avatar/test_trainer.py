import pytest
import torch
from scene_helpers import ring_cameras, toy_capture

from avatarpose_core.avatar.encoding import HashGridConfig
from avatarpose_core.avatar.errors import AvatarError
from avatarpose_core.avatar.evaluation import render_camera, score_view
from avatarpose_core.avatar.field import FieldConfig
from avatarpose_core.avatar.occupancy import OccupancyConfig
from avatarpose_core.avatar.person import AvatarConfig
from avatarpose_core.avatar.renderer import RendererConfig
from avatarpose_core.avatar.sampler import SamplerConfig
from avatarpose_core.avatar.trainer import AvatarTrainer, AvatarTrainerConfig, polynomial_decay
from avatarpose_core.avatar.views import frame_bodies

pytestmark = pytest.mark.usefixtures("single_thread")


@pytest.fixture(scope="module")
def capture(toy_body):
    return toy_capture(toy_body, cameras=ring_cameras(5, width=32, height=40, focal=45.0))


def small_config(iterations: int) -> AvatarTrainerConfig:
    return AvatarTrainerConfig(
        avatar=AvatarConfig(field=FieldConfig(encoding=HashGridConfig(levels=6, log2_hashmap_size=12)),
                            occupancy=OccupancyConfig(resolution=32, half_extent=1.2)),
        renderer=RendererConfig(sampler=SamplerConfig(min_step=0.02, max_samples=64)),
        iterations=iterations, views_per_step=2, patches_per_person=2, patch_size=8, box_rays=32,
        lr=3e-2, occupancy_update_every=10, occupancy_warmup=10)


def held_out_scores(trainer, toy_body, frames, people, camera):
    ids = sorted(trainer.avatars)
    bodies = frame_bodies(toy_body, people, ids, trainer.config.avatar.deformer.hip_angle)[0]
    rgb, alpha = render_camera(trainer.renderer, camera, [trainer.avatars[i] for i in ids], bodies)
    view = frames[0][camera.name]
    return score_view(rgb, alpha, view.image, view.mask, trainer.config.renderer.background)


def test_training_improves_the_held_out_view_and_warm_starts(toy_body, capture):
    frames, people, cameras = capture
    train_cams = [c.name for c in cameras[:4]]
    trainer = AvatarTrainer(toy_body, small_config(50))
    trainer._ensure_avatars(people, torch.Generator().manual_seed(0))
    before = held_out_scores(trainer, toy_body, frames, people, cameras[4])
    stats = trainer.fit(frames, people, cameras=train_cams, progress=False)
    after = held_out_scores(trainer, toy_body, frames, people, cameras[4])
    assert stats.steps == 50
    assert after.psnr > before.psnr + 3.0 and after.iou > 0.6, (before, after)
    # a later window starts from the learned avatars (same objects, state kept)
    again = AvatarTrainer(toy_body, small_config(1), avatars=trainer.avatars)
    again.fit(frames, people, cameras=train_cams, progress=False)
    assert again.avatars[0] is trainer.avatars[0]
    state = trainer.avatars[0].state_dict()
    assert "occupancy.occupied" in state and "field.encoding.table" in state


def test_presets_and_schedule():
    fast = AvatarTrainerConfig.preset("cpu_fast", iterations=5)
    assert fast.iterations == 5 and AvatarTrainerConfig.preset("release").patch_size == 32
    with pytest.raises(AvatarError, match="unknown avatar trainer preset"):
        AvatarTrainerConfig.preset("gpu_huge")
    assert polynomial_decay(0, 10, 1.5) == 1.0 and polynomial_decay(10, 10, 1.5) == 0.0


def test_fit_rejects_mismatched_inputs(toy_body, capture):
    frames, people, _ = capture
    with pytest.raises(AvatarError, match="frames but"):
        AvatarTrainer(toy_body, small_config(1)).fit(frames, people + people, progress=False)
