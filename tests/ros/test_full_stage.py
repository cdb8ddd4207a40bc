"""`--stage full` end to end on a small bag: refined people published, init and refined scored side by side,
avatars kept across windows by track id (not relearned), and dropped once a person is gone."""
from __future__ import annotations

import numpy as np
import pytest
import torch

from avatarpose_core.rosmsg import BagReader, people_from_msg
from avatarpose_core.synth.export import write_bag
from avatarpose_core.synth.scene import SceneConfig, make_scene
from avatarpose_ros.config import RefinerConfig
from avatarpose_ros.transports.bag import run_bag


@pytest.fixture(scope="module")
def small_bag(tmp_path_factory):
    torch.set_num_threads(1)
    capture = make_scene(SceneConfig(people=2, cameras=4, frames=4, width=160, height=120, motion=("hug",), seed=2))
    return write_bag(capture, tmp_path_factory.mktemp("bag") / "hug")


def test_full_stage_publishes_refined_people_and_scores_both_stages(small_bag, tmp_path):
    config = RefinerConfig(stage="full", refine_preset="preview", window=2, stride=2)
    run = run_bag(small_bag, tmp_path / "out", config, progress=False)
    assert run.error is None and run.published == 4
    assert set(run.scores) == {"init", "full"} and all(s is not None for s in run.scores.values())
    assert set(run.penetration) == {"init", "full"}
    init, full = run.pipeline.stage_results["init"], run.pipeline.stage_results["full"]
    moved = [np.abs(a.body_pose - b.body_pose).max() for fa, fb in zip(init, full) for a, b in zip(fa.people, fb.people)]
    assert max(moved) > 1e-3                                   # the refinement changed the poses
    with BagReader(run.output) as bag:
        published = [people_from_msg(msg, i) for i, (_, _, _, msg) in enumerate(bag.messages(["/avatarpose/people"]))]
    for out, refined in zip(published, full):                 # what went out is the refined people
        for p, q in zip(out.people, refined.people):
            assert np.allclose(p.body_pose, q.body_pose, atol=1e-6)
    stage = run.pipeline.stages[-1]
    assert stage.name == "full" and sorted(stage.avatars) == sorted(p.track_id for p in full[-1].people)
    # the second window warm-started the first window's avatars: one fresh field initialisation in all
    first_block = stage.last_stats.blocks[0]
    assert first_block.kind == "avatar" and first_block.steps == config_steps("later")


def config_steps(which: str) -> int:
    from avatarpose_core.refine import RefineConfig
    preset = RefineConfig.preset("preview")
    return (preset.later_avatar if which == "later" else preset.first_avatar).iterations


def test_avatars_of_people_gone_longer_than_the_timeout_are_dropped():
    from avatarpose_ros.stages import drop_stale_avatars

    avatars, seen = {0: "avatar 0", 1: "avatar 1"}, {0: 4_500_000_000, 1: 3_000_000_000}
    assert drop_stale_avatars(avatars, seen, 5_000_000_000, 1.0) == [1]     # person 1 gone for 2 s
    assert avatars == {0: "avatar 0"} and seen == {0: 4_500_000_000}
    assert drop_stale_avatars(avatars, seen, 5_000_000_000, 1.0) == []
