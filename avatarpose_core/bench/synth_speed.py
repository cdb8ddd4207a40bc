"""Speed of the synthetic capture renderer, and the rasteriser options it was chosen from.

    python -m avatarpose_core.bench.synth_speed [--cameras 4] [--frames 16] [--size 256x192] [--repeats 3]

Times `make_scene` end to end (posing, room, rasterisation, texturing, masks, detector) for 2 people
(the motion itself, BVH retargeting or procedural, is made once and timed apart),
then rasterises the same posed meshes with the numba kernel and with the vectorised numpy kernel (the
alternative measured before choosing numba, kept as the fallback) in the same run, checks they agree
(share of pixels with the same face), and prints the ratio: the two kernels alternate, 5 runs each, medians and
the spread of the per-pair ratios. make_scene is reported as best, median and max of `--repeats`. JSON on
the last line. The budget: 4 cameras x 16 frames x 2 people at 256x192 under 30 s.
"""
from __future__ import annotations

import argparse
import json
import time

import numpy as np

from avatarpose_core.synth.raster import project_vertices, rasterize


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--cameras", type=int, default=4)
    parser.add_argument("--frames", type=int, default=16)
    parser.add_argument("--size", default="256x192")
    parser.add_argument("--repeats", type=int, default=3, help="timed repeats of make_scene (best, median, max reported)")
    parser.add_argument("--motion", nargs="+", default=None, help="motion (default: SceneConfig's)")
    args = parser.parse_args(argv)
    width, height = (int(v) for v in args.size.split("x"))

    import torch

    from avatarpose_core.body import load_body_model
    from avatarpose_core.synth.scene import SceneConfig, load_motion, make_scene

    torch.set_num_threads(max(1, torch.get_num_threads()))
    model = load_body_model()
    kwargs = dict(cameras=args.cameras, frames=args.frames, width=width, height=height)
    if args.motion:
        kwargs["motion"] = tuple(args.motion)
    config = SceneConfig(**kwargs)
    t0 = time.perf_counter()
    motion = load_motion(config, model)
    motion_s = time.perf_counter() - t0  # the motion modules' part, timed apart from rendering
    t0 = time.perf_counter()
    make_scene(SceneConfig(**{**kwargs, "frames": 1, "cameras": 1}), body_model=model, motion=motion)
    warmup = time.perf_counter() - t0  # numba cache load / first compile, body model first call

    times = []
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        capture = make_scene(config, body_model=model, motion=motion)
        times.append(time.perf_counter() - t0)
    scene_s = min(times)
    scene_spread = {"min": round(min(times), 3), "median": round(float(np.median(times)), 3), "max": round(max(times), 3)}

    # Rasteriser options on the same posed people (one frame, all cameras), in this run.
    with torch.no_grad():
        verts = []
        for p in motion.people:
            out = model(torch.tensor(p.betas[None], dtype=torch.float32), torch.tensor(p.global_orient[:1], dtype=torch.float32),
                        torch.tensor(p.body_pose[:1], dtype=torch.float32), torch.tensor(p.transl[:1], dtype=torch.float32))
            verts.append(out.vertices[0].numpy().astype(np.float64))
    faces = model.faces.numpy().astype(np.int64)
    V = len(verts[0])
    all_v = np.concatenate(verts)
    all_f = np.concatenate([faces + k * V for k in range(len(verts))])
    projected = [project_vertices(cam, all_v) for cam in capture.cameras.values()]

    def numba() -> None:
        for uv, z, ok in projected:
            rasterize(uv, z, all_f, width, height, valid=ok, backend="numba")

    def numpy_kernel() -> None:
        for uv, z, ok in projected:
            rasterize(uv, z, all_f, width, height, valid=ok, backend="numpy")

    raster = {"numba": [], "numpy": []}
    for _ in range(5):  # the two kernels alternate, the same number of times: a busy spell hits both
        for name, fn in (("numba", numba), ("numpy", numpy_kernel)):
            t = time.perf_counter()
            fn()
            raster[name].append(time.perf_counter() - t)
    t_numba, t_numpy = float(np.median(raster["numba"])), float(np.median(raster["numpy"]))
    ratios = sorted(b / a for a, b in zip(raster["numba"], raster["numpy"]))
    agree = []
    for uv, z, ok in projected:
        a = rasterize(uv, z, all_f, width, height, valid=ok, backend="numba")
        b = rasterize(uv, z, all_f, width, height, valid=ok, backend="numpy")
        agree.append(float((a.face == b.face).mean()))
    result = {
        "cameras": args.cameras, "frames": args.frames, "people": len(motion.people), "size": [width, height],
        "triangles": int(len(all_f)), "motion": motion.name,
        "motion_s": round(motion_s, 3), "warmup_s": round(warmup, 3), "make_scene_s": round(scene_s, 3),
        "make_scene_s_spread": scene_spread, "repeats": args.repeats,
        "make_scene_per_view_ms": round(1000 * scene_s / (args.cameras * args.frames), 2),
        "budget_s": 30.0, "within_budget": scene_s < 30.0,
        "raster_numba_ms_per_view": round(1000 * t_numba / len(projected), 3),
        "raster_numpy_ms_per_view": round(1000 * t_numpy / len(projected), 3),
        "numpy_over_numba": round(float(np.median(ratios)), 1),
        "numpy_over_numba_spread": {"min": round(ratios[0], 1), "max": round(ratios[-1], 1)},
        "face_agreement": round(min(agree), 5),
    }
    print(f"make_scene: {args.cameras} cameras x {args.frames} frames x {len(motion.people)} people "
          f"({len(all_f)} triangles) at {width}x{height}: {scene_s:.2f} s (best of {args.repeats}; median "
          f"{scene_spread['median']:.2f}, max {scene_spread['max']:.2f}; warm-up {warmup:.2f} s); budget 30 s; making the motion {motion.name!r} took {motion_s:.2f} s")
    print(f"rasterise one view (medians of 5 alternating runs): numba {result['raster_numba_ms_per_view']:.2f} ms, "
          f"vectorised numpy {result['raster_numpy_ms_per_view']:.2f} ms ({result['numpy_over_numba']}x, min "
          f"{ratios[0]:.1f}, max {ratios[-1]:.1f}); "
          f"face agreement {result['face_agreement']:.4f}")
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
