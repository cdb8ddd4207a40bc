"""Hash-grid encoding throughput: the fast backend against the naive formulation, measured in the same run.

    python -m avatarpose_core.bench.hashgrid [--threads 2] [--batch 65536] [--repeats 5] [--fresh-build]

For the release configuration (Instant-NGP: 16 levels x 2, 2^19 rows) and the CPU configuration
(``HashGridConfig.cpu()``), measures samples per second of
  - forward only (no autograd), and
  - forward + backward w.r.t. the table (avatar training) and w.r.t. table and points (pose refinement),
for the ``auto`` backend (the C++ kernels on CPU), the vectorised ``torch`` backend (the CUDA path), and
the ``naive`` reference (these two on ``--baseline-batch`` samples, ``--baseline-repeats`` times: they are
~100x slower). Each figure is the best of interleaved runs (the machine is shared, so the minimum is the
least noisy estimate). ``--fresh-build`` first builds the C++ kernels in an empty
folder to time a first build. Targets on 2 cores, CPU configuration: >= 10x naive and >= 1 M samples/s
forward + backward. Prints a table, then JSON on the last line.
"""
from __future__ import annotations

import argparse
import json
import logging
import math
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable

import torch

from avatarpose_core.avatar.encoding import HashGridConfig, HashGridEncoding
from avatarpose_core.avatar.trainer import PRESETS

CONFIGS = {
    "release": HashGridConfig.release(),
    "cpu": HashGridConfig.cpu(),
    # what the avatar trainer's CPU preset (AvatarTrainerConfig.preset("cpu_fast")) actually trains with
    "avatar_cpu_fast": PRESETS["cpu_fast"].avatar.field.encoding,
    # alternatives the CPU configuration was chosen against (see HashGridConfig.cpu)
    "cpu_scale_1.5": HashGridConfig.cpu(per_level_scale=1.5),  # Instant-NGP's growth: finest 1383
    "cpu_2^18": HashGridConfig.cpu(log2_hashmap_size=18),
    "cpu_8_levels": HashGridConfig.cpu(levels=8, log2_hashmap_size=15, per_level_scale=1.5),
}
BACKENDS = ("auto", "torch", "naive")
MODES = ("forward", "train", "train_x")  # train: grads w.r.t. the table; train_x: also w.r.t. the points


def _step(encoding: HashGridEncoding, x: torch.Tensor, grad: torch.Tensor, mode: str) -> Callable[[], None]:
    """One timed call of ``mode``: forward under no_grad, or forward + backward with a fixed output gradient."""
    if mode == "forward":
        def run() -> None:
            with torch.no_grad():
                encoding(x)
        return run
    points = x.detach().requires_grad_(mode == "train_x")

    def run() -> None:
        encoding.table.grad = None
        encoding(points).backward(grad)
    return run


def measure(config: HashGridConfig, batch: int, repeats: int, baseline_batch: int, baseline_repeats: int,
            seed: int = 0) -> dict:
    """Best-of-repeats samples/s of every backend and mode for one configuration.

    The naive and torch backends run ``baseline_batch`` samples (a slice of the same points), fewer times:
    they are ~100x slower, and their per-sample rate no longer depends on the batch at these sizes.
    """
    g = torch.Generator().manual_seed(seed)
    x = torch.rand(batch, 3, generator=g)
    encodings = {}
    for backend in BACKENDS:
        enc = HashGridEncoding(HashGridConfig(**{**config.__dict__, "backend": backend}))
        encodings[backend] = enc
    encodings["torch"].table.data.copy_(encodings["auto"].table.data)
    encodings["naive"].table.data.copy_(encodings["auto"].table.data)
    grad = torch.randn(batch, config.output_dim, generator=g)
    sizes = {b: batch if b == "auto" else min(batch, baseline_batch) for b in BACKENDS}
    steps = {(b, m): _step(encodings[b], x[: sizes[b]], grad[: sizes[b]], m) for b in BACKENDS for m in MODES}
    for run in steps.values():  # warm-up: extension load, allocator, OpenMP pool
        run()
    best = {key: float("inf") for key in steps}
    for rep in range(repeats):  # interleaved, so that a busy spell of the machine hits every backend
        for (backend, mode), run in steps.items():
            if backend != "auto" and rep >= baseline_repeats:
                continue
            start = time.perf_counter()
            run()
            best[backend, mode] = min(best[backend, mode], time.perf_counter() - start)
    rate = {(b, m): sizes[b] / seconds for (b, m), seconds in best.items()}
    result = {
        "levels": config.levels, "features_per_level": config.features_per_level,
        "log2_hashmap_size": config.log2_hashmap_size, "base_resolution": config.base_resolution,
        "per_level_scale": config.per_level_scale, "params": encodings["auto"].table.numel(),
        "finest_resolution": encodings["auto"].layout.resolutions[-1],
        "dense_levels": encodings["auto"].layout.hashed.count(False),
        "backend": encodings["auto"].backend_for(x.device), "batch": batch, "baseline_batch": sizes["naive"],
        # the headline figures: forward + backward w.r.t. the table
        "samples_per_s": rate["auto", "train"], "naive_samples_per_s": rate["naive", "train"],
        "speedup": rate["auto", "train"] / rate["naive", "train"],
        "forward_samples_per_s": rate["auto", "forward"], "naive_forward_samples_per_s": rate["naive", "forward"],
        "forward_speedup": rate["auto", "forward"] / rate["naive", "forward"],
        "x_grad_samples_per_s": rate["auto", "train_x"], "naive_x_grad_samples_per_s": rate["naive", "train_x"],
        "x_grad_speedup": rate["auto", "train_x"] / rate["naive", "train_x"],
        "torch_samples_per_s": rate["torch", "train"], "torch_forward_samples_per_s": rate["torch", "forward"],
    }
    return result


def surface_colour_task(points: int, seed: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Points near the bundled body model's rest surface (2 mm normal jitter), in the unit cube, and colours.

    The colour of a point is a procedural texture of its surface point (4 cm and 2 cm stripes, an 8 cm
    checker): the kind of signal an avatar's radiance field learns around the body; 2 cm is about the
    finest detail a 256 x 192 view of a person (~1.1 cm per pixel) shows.
    Returns (points (P, 3) in [0, 1]^3, colours (P, 3) in [0, 1]).
    """
    from avatarpose_core.body import load_body_model

    body = load_body_model()
    v, faces = body.v_template.double(), body.faces
    g = torch.Generator().manual_seed(seed)
    tri = v[faces]  # (F, 3, 3)
    area = torch.linalg.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]).norm(dim=-1)
    face = torch.multinomial(area, points, replacement=True, generator=g)
    a, b = torch.rand(points, generator=g, dtype=torch.float64), torch.rand(points, generator=g, dtype=torch.float64)
    flip = a + b > 1
    a, b = torch.where(flip, 1 - a, a), torch.where(flip, 1 - b, b)
    t = tri[face]
    surface = t[:, 0] + a[:, None] * (t[:, 1] - t[:, 0]) + b[:, None] * (t[:, 2] - t[:, 0])
    normal = torch.linalg.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
    normal = normal / normal.norm(dim=-1, keepdim=True).clamp_min(1e-12)
    x = surface + normal * 0.002 * torch.randn(points, 1, generator=g, dtype=torch.float64)
    colour = torch.stack([
        0.5 + 0.5 * torch.sin(2 * math.pi * surface[:, 1] / 0.04),
        ((torch.floor(surface[:, 0] / 0.08) + torch.floor(surface[:, 1] / 0.08)) % 2).double(),
        0.5 + 0.5 * torch.sin(2 * math.pi * (surface[:, 0] + surface[:, 2]) / 0.02),
    ], dim=-1)
    lo, hi = v.min(0).values, v.max(0).values
    side = 1.1 * (hi - lo).max()
    unit = (x - (lo + hi) / 2) / side + 0.5
    return unit.float(), colour.float()


def fit_quality(config: HashGridConfig, steps: int, batch: int = 8192, seed: int = 0) -> dict:
    """Train encoding + MLP (2 x 64) on ``surface_colour_task`` for ``steps``; held-out PSNR and seconds.

    Equal steps isolate what the configuration can learn; the seconds say what it costs.

    Adam at Instant-NGP's settings (lr 1e-2, betas 0.9/0.99, eps 1e-15); the Adam step over the table is
    part of the time, as it is for the avatar trainer.
    """
    torch.manual_seed(seed)
    x, colour = surface_colour_task(400_000, seed)
    x_test, colour_test = surface_colour_task(65536, seed + 1)
    encoding = HashGridEncoding(config)
    mlp = torch.nn.Sequential(torch.nn.Linear(config.output_dim, 64), torch.nn.ReLU(), torch.nn.Linear(64, 64),
                              torch.nn.ReLU(), torch.nn.Linear(64, 3))
    optimizer = torch.optim.Adam([*encoding.parameters(), *mlp.parameters()], lr=1e-2, betas=(0.9, 0.99), eps=1e-15)
    g = torch.Generator().manual_seed(seed)
    start = time.perf_counter()
    for _ in range(steps):
        idx = torch.randint(0, x.shape[0], (batch,), generator=g)
        loss = torch.nn.functional.mse_loss(torch.sigmoid(mlp(encoding(x[idx]))), colour[idx])
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
    seconds = time.perf_counter() - start
    with torch.no_grad():
        mse = torch.nn.functional.mse_loss(torch.sigmoid(mlp(encoding(x_test))), colour_test).item()
    return {"fit_steps": steps, "fit_batch": batch, "fit_seconds": seconds,
            "fit_psnr_db": -10 * math.log10(max(mse, 1e-12))}


def time_first_build() -> float:
    """Seconds to build and load the C++ kernels into an empty extension folder, in a fresh interpreter."""
    with tempfile.TemporaryDirectory() as tmp:
        code = ("import time, torch; from avatarpose_core.avatar.hash_kernels_cpp import load_library; "
                "t = time.perf_counter(); ok = load_library() is not None; print(ok, time.perf_counter() - t)")
        done = subprocess.run([sys.executable, "-c", code], env={**os.environ, "TORCH_EXTENSIONS_DIR": tmp},
                              capture_output=True, text=True, check=True)
    ok, seconds = done.stdout.split()
    if ok != "True":
        raise RuntimeError(f"the C++ hash-grid kernels failed to build: {done.stderr.strip()}")
    return float(seconds)


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--threads", type=int, default=2, help="torch / OpenMP threads")
    parser.add_argument("--batch", type=int, default=65536, help="samples per call")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--baseline-batch", type=int, default=8192, help="samples per call of naive/torch")
    parser.add_argument("--baseline-repeats", type=int, default=2)
    parser.add_argument("--configs", default="release,cpu,avatar_cpu_fast", help=f"comma-separated, from {sorted(CONFIGS)}")
    parser.add_argument("--fit-steps", type=int, default=0,
                        help="also train each configuration this many steps on a body-surface colour field")
    parser.add_argument("--fresh-build", action="store_true", help="time a first build of the C++ kernels")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(name)s: %(message)s")
    torch.set_num_threads(args.threads)

    report: dict = {"threads": args.threads, "batch": args.batch, "repeats": args.repeats,
                    "baseline_batch": args.baseline_batch, "baseline_repeats": args.baseline_repeats}
    if args.fresh_build:
        report["first_build_s"] = time_first_build()
    from avatarpose_core.avatar.hash_kernels_cpp import load_library

    start = time.perf_counter()
    load_library()
    report["cached_load_s"] = time.perf_counter() - start
    report["configs"] = {}
    for name in args.configs.split(","):
        if name not in CONFIGS:
            parser.error(f"unknown configuration {name!r}; choose from {sorted(CONFIGS)}")
        r = measure(CONFIGS[name], args.batch, args.repeats, args.baseline_batch, args.baseline_repeats)
        if args.fit_steps > 0:
            r.update(fit_quality(CONFIGS[name], args.fit_steps))
        report["configs"][name] = r
        print(f"{name}: {r['levels']} levels x {r['features_per_level']}, 2^{r['log2_hashmap_size']} rows, "
              f"{r['params'] / 1e6:.2f} M params, backend {r['backend']}, batch {args.batch} "
              f"(naive/torch {r['baseline_batch']}), {args.threads} threads")
        for label, fast, naive in (("forward", "forward_samples_per_s", "naive_forward_samples_per_s"),
                                   ("fwd+bwd (table)", "samples_per_s", "naive_samples_per_s"),
                                   ("fwd+bwd (table, x)", "x_grad_samples_per_s", "naive_x_grad_samples_per_s")):
            print(f"  {label:20s} {r[fast] / 1e6:7.3f} M/s   naive {r[naive] / 1e6:7.3f} M/s   "
                  f"x{r[fast] / r[naive]:6.1f}")
        print(f"  torch backend        fwd {r['torch_forward_samples_per_s'] / 1e6:.3f} M/s, "
              f"fwd+bwd {r['torch_samples_per_s'] / 1e6:.3f} M/s")
        if "fit_psnr_db" in r:
            print(f"  fit: {r['fit_steps']} steps of {r['fit_batch']} in {r['fit_seconds']:.1f} s, "
                  f"held-out PSNR {r['fit_psnr_db']:.2f} dB")
    print(json.dumps(report))
    return report


if __name__ == "__main__":
    main()
