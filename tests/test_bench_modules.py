"""Every benchmark runs end to end in its smallest configuration and prints its JSON on the last line: a
moved module, a renamed option or a broken measurement fails here, not in a user's hands."""
from __future__ import annotations

import json
import math
import pkgutil

import pytest
import torch

import avatarpose_core.bench as bench
from avatarpose_core.shared_data import SHARED_DATA

MODULES = sorted(m.name for m in pkgutil.iter_modules(bench.__path__))

#: The smallest configuration of each benchmark ("{tmp}": a temporary folder).
SMALLEST = {
    # 6 frames: longer than a track's confirmation (5 frames seen by 3 views; shorter runs publish only
    # people that every view saw in every frame)
    "init_synth": ["--scenes", "hug", "--frames", "6", "--cameras", "3", "--camera-scenes", "hug",
                   "--people-scenes", "hug", "--people-counts", "3"],
    "hashgrid": ["--configs", "cpu_8_levels", "--batch", "1024", "--repeats", "2"],
    "synth_speed": ["--cameras", "1", "--frames", "2", "--size", "64x48", "--repeats", "1", "--motion",
                    "arm_over_shoulder"],
    "rosmsg_io": ["--frames", "4"],
    "body_model": ["--repeats", "2", "--threads", "1"],
    "avatar": ["--budget", "1", "--checkpoints", "1", "--frames", "2", "--size", "96x72", "--out", "{tmp}"],
    "interpenetration": ["--frames", "1", "--repeats", "1"],
    "refine": ["--captures", "hug_clothed", "--methods", "init,ours", "--frames", "2", "--preset", "preview",
               "--picture", "hug_clothed", "--out", "{tmp}", "--threads", "1"],
}
#: Benchmarks whose smallest configuration is their whole run, done by a test that pins its figures.
RUN_ELSEWHERE = {"shelf": "tests/core/init/test_init_shelf.py",
                 "shelf_ceiling": "tests/core/init/test_shelf_ceiling.py"}


def test_every_benchmark_is_run_by_a_test():
    assert {"shelf", "init_synth", "hashgrid", "avatar", "synth_speed", "rosmsg_io", "body_model",
            "interpenetration", "refine"} <= set(MODULES)
    assert set(MODULES) == set(SMALLEST) | set(RUN_ELSEWHERE)


@pytest.fixture
def run_bench(capsys, tmp_path):
    """Run `python -m avatarpose_core.bench.NAME` in-process with its smallest arguments; its JSON result.
    torch's thread count is restored afterwards (benchmarks set it for themselves)."""
    threads = torch.get_num_threads()

    def run(name: str) -> dict:
        import importlib
        module = importlib.import_module(f"avatarpose_core.bench.{name}")
        module.main([a.replace("{tmp}", str(tmp_path)) for a in SMALLEST[name]])
        return json.loads(capsys.readouterr().out.strip().splitlines()[-1])

    yield run
    torch.set_num_threads(threads)


def test_init_synth(run_bench):
    result = run_bench("init_synth")
    (scene,) = result["scenes"]
    assert scene["motion"] == "hug" and scene["cameras"] == 3 and scene["frames"] == 6
    for variant in ("triangulated", "smpl_fit_3d", "smpl_fit_2d"):
        assert 0 < scene[variant]["mpjpe"] < 150 and scene[variant]["pcp"] > 50, (variant, scene[variant])
    rows = result["camera_count"]["rows"]
    assert sorted(rows, key=int) == ["2", "3", "4", "8"]
    for n, row in rows.items():
        for variant in ("triangulated", "smpl_fit_3d"):
            assert row[variant]["recall"] == 1.0 and 0 < row[variant]["mpjpe"] < 150, (n, variant, row[variant])
            assert row[variant]["nan_joints"] == 0
    assert 0.8 < result["camera_loss"]["summary"]["smpl_fit_3d"]["ratio_mean"] < 2.0
    (people,) = result["people_count"]["rows"].items()
    assert people[0] == "3" and people[1]["smpl_fit_3d"]["recall"] > 0.9 and people[1]["smpl_fit_3d"]["tracks"] >= 3


def test_hashgrid(run_bench):
    result = run_bench("hashgrid")
    r = result["configs"]["cpu_8_levels"]
    assert r["batch"] == 1024 and r["repeats"] == 2 and r["backend"] == "cpp"
    for key, spread in r["spread"].items():
        assert 0 < spread["min"] <= spread["median"] <= spread["max"], key
    assert r["speedup"] == r["spread"]["train_speedup"]["median"]


def test_synth_speed(run_bench):
    result = run_bench("synth_speed")
    assert result["within_budget"] and result["face_agreement"] > 0.999
    assert result["raster_numba_ms_per_view"] > 0 and result["numpy_over_numba"] > 0


def test_rosmsg_io(run_bench):
    result = run_bench("rosmsg_io")
    assert all(math.isfinite(v) and v >= 0 for v in result.values() if isinstance(v, float))
    assert result["rgb8_ms"] > 0 and result["copy_baseline_ms"] > 0


def test_body_model(run_bench):
    result = run_bench("body_model")
    assert result["threads"] == 1
    for key in ("batch2_fwd", "batch2_fwd_bwd", "batch32_fwd", "batch32_fwd_bwd"):
        r = result[key]
        assert r["ours_ms"] > 0 and r["smplx_ms"] > 0
        assert r["ratio_spread"]["min"] <= r["ratio"] <= r["ratio_spread"]["max"], key


@pytest.mark.skipif(not (SHARED_DATA / "cmu_interaction").is_dir(), reason="CMU motion capture not in ../shared/data")
def test_avatar(run_bench, tmp_path):
    result = run_bench("avatar")
    assert result["frames"] == 2 and result["size"] == [96, 72] and result["steps"] >= 1
    assert result["psnr_db"] > 15 and 0 < result["iou"] <= 1
    assert (tmp_path / "avatar_heldout.png").stat().st_size > 1000


def test_interpenetration(run_bench):
    result = run_bench("interpenetration")
    assert result["frames"] == 1 and result["push_m"] == 0.03
    assert all(v[0] > 1.0 for k, v in result.items() if k.endswith("_cm3"))   # pushed together: they overlap
    assert all(result[k] > 0 for k in result if k.endswith("_ms")) and result["max_depth_m"][0] > 0.005


def test_refine(run_bench, tmp_path):
    result = run_bench("refine")
    (capture,) = result["captures"]
    assert capture["capture"] == "hug_clothed" and capture["frames"] == 2 and capture["clothing"] > 0
    assert set(result["mpjpe_mm"]) == {"init", "ours"} and set(result["penetration_cm3"]) == {"init", "ours"}
    for method in ("init", "ours"):
        assert 0 < result["mpjpe_mm"][method] < 200 and result["penetration_cm3"][method] >= 0
    assert (tmp_path / "refine_hug_clothed.png").stat().st_size > 1000
