"""Speed of the synthetic capture renderer, and the rasteriser options it was chosen from.

    python -m avatarpose_core.bench.synth_speed [--cameras 4] [--frames 16] [--size 256x192] [--repeats 3]

Times `make_scene` end to end (posing, room, rasterisation, texturing, masks, detector) for 2 people
(the motion itself, BVH retargeting or procedural, is made once and timed apart),
then rasterises the same posed meshes with the numba kernel and with a vectorised numpy tile rasteriser
(the alternative measured before choosing numba) in the same run, checks they agree, and prints the
ratio. JSON on the last line. The budget: 4 cameras x 16 frames x 2 people at 256x192 under 30 s.
"""
from __future__ import annotations

import argparse
import json
import time

import numpy as np

from avatarpose_core.synth.raster import NEAR_PLANE, project_vertices, rasterize


def numpy_rasterize(uv: np.ndarray, z: np.ndarray, faces: np.ndarray, width: int, height: int,
                    chunk: int = 4096) -> tuple[np.ndarray, np.ndarray]:
    """Vectorised numpy z-buffer: every (triangle, bbox pixel) pair of a chunk at once, resolved by a
    lexicographic sort on (pixel, depth). Returns face (H, W) int32 and depth (H, W) float32."""
    face_out = np.full(height * width, -1, np.int64)
    depth_out = np.full(height * width, np.inf)
    tri = uv[faces]  # (F, 3, 2)
    zt = z[faces]
    keep = (zt > NEAR_PLANE).all(1)
    lo = np.maximum(np.ceil(tri.min(1)), 0).astype(int)
    hi = np.minimum(np.floor(tri.max(1)), [width - 1, height - 1]).astype(int)
    keep &= (hi >= lo).all(1)
    ids = np.flatnonzero(keep)
    for s in range(0, len(ids), chunk):
        f = ids[s:s + chunk]
        nx, ny = hi[f, 0] - lo[f, 0] + 1, hi[f, 1] - lo[f, 1] + 1
        counts = nx * ny
        owner = np.repeat(np.arange(len(f)), counts)
        local = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
        px = lo[f, 0][owner] + local % nx[owner]
        py = lo[f, 1][owner] + local // nx[owner]
        (x0, y0), (x1, y1), (x2, y2) = (tri[f][owner, k].T for k in range(3))
        area = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0)
        with np.errstate(divide="ignore", invalid="ignore"):
            b0 = ((x1 - px) * (y2 - py) - (x2 - px) * (y1 - py)) / area
            b1 = ((x2 - px) * (y0 - py) - (x0 - px) * (y2 - py)) / area
        b2 = 1 - b0 - b1
        inside = (b0 >= 0) & (b1 >= 0) & (b2 >= 0) & (area != 0)
        zz = zt[f][owner]
        d = 1.0 / (b0 / zz[:, 0] + b1 / zz[:, 1] + b2 / zz[:, 2])
        pix, d, face = (py * width + px)[inside], d[inside], f[owner][inside]
        order = np.lexsort((d, pix))
        pix, d, face = pix[order], d[order], face[order]
        first = np.ones(len(pix), bool)
        first[1:] = pix[1:] != pix[:-1]
        pix, d, face = pix[first], d[first], face[first]
        better = d < depth_out[pix]
        depth_out[pix[better]] = d[better]
        face_out[pix[better]] = face[better]
    return face_out.reshape(height, width).astype(np.int32), depth_out.reshape(height, width).astype(np.float32)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--cameras", type=int, default=4)
    parser.add_argument("--frames", type=int, default=16)
    parser.add_argument("--size", default="256x192")
    parser.add_argument("--repeats", type=int, default=3, help="timed repeats (best is reported)")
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

    def best(fn, n=5):
        out = []
        for _ in range(n):
            t = time.perf_counter()
            fn()
            out.append(time.perf_counter() - t)
        return min(out)

    t_numba = best(lambda: [rasterize(uv, z, all_f, width, height, valid=ok) for uv, z, ok in projected])
    t_numpy = best(lambda: [numpy_rasterize(uv, z, all_f, width, height) for uv, z, _ in projected], n=2)
    agree = []
    for uv, z, ok in projected:
        a = rasterize(uv, z, all_f, width, height, valid=ok)
        face, _ = numpy_rasterize(uv, z, all_f, width, height)
        agree.append(float(((a.face >= 0) == (face >= 0)).mean()))
    result = {
        "cameras": args.cameras, "frames": args.frames, "people": len(motion.people), "size": [width, height],
        "triangles": int(len(all_f)), "motion": motion.name,
        "motion_s": round(motion_s, 3), "warmup_s": round(warmup, 3), "make_scene_s": round(scene_s, 3),
        "make_scene_per_view_ms": round(1000 * scene_s / (args.cameras * args.frames), 2),
        "budget_s": 30.0, "within_budget": scene_s < 30.0,
        "raster_numba_ms_per_view": round(1000 * t_numba / len(projected), 3),
        "raster_numpy_ms_per_view": round(1000 * t_numpy / len(projected), 3),
        "numpy_over_numba": round(t_numpy / t_numba, 1),
        "coverage_agreement": round(min(agree), 5),
    }
    print(f"make_scene: {args.cameras} cameras x {args.frames} frames x {len(motion.people)} people "
          f"({len(all_f)} triangles) at {width}x{height}: {scene_s:.2f} s (best of {args.repeats}; "
          f"warm-up {warmup:.2f} s); budget 30 s; making the motion {motion.name!r} took {motion_s:.2f} s")
    print(f"rasterise one view: numba {result['raster_numba_ms_per_view']:.2f} ms, vectorised numpy "
          f"{result['raster_numpy_ms_per_view']:.2f} ms ({result['numpy_over_numba']}x); "
          f"coverage agreement {result['coverage_agreement']:.4f}")
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
