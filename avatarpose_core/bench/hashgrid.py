"""Hash-grid encoding throughput: the fast backend against the naive formulation, measured in the same run.

    python -m avatarpose_core.bench.hashgrid [--threads 2] [--batch 65536] [--repeats 5] [--configs cpu,...]
                                             [--fresh-build]

For the release configuration (Instant-NGP: 16 levels x 2, 2^19 rows), the CPU configuration
(``HashGridConfig.cpu()``) and the avatar trainer's CPU preset, measures samples per second of
  - forward only (no autograd), and
  - forward + backward w.r.t. the table (avatar training) and w.r.t. table and points (pose refinement),
for the ``auto`` backend (the C++ kernels on CPU), the vectorised ``torch`` backend (the CUDA path), and
the ``naive`` reference. Every backend runs the same points (``--batch``), the same number of times
(``--repeats``), interleaved (repetition r runs every backend and mode once before repetition r + 1), so
a busy spell of the shared machine hits them all. Rates are given as min / median / max over the
repetitions; a speed-up is the median (and min / max) of the per-repetition ratios, naive time over fast
time within the same repetition. ``--fresh-build`` first builds the C++ kernels in an empty folder to
time a first build. Targets on 2 cores, CPU configuration: >= 10x naive and >= 1 M samples/s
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


def _spread(values: list[float]) -> dict:
    v = sorted(values)
    return {"min": v[0], "median": v[len(v) // 2] if len(v) % 2 else 0.5 * (v[len(v) // 2 - 1] + v[len(v) // 2]),
            "max": v[-1]}


def measure(config: HashGridConfig, batch: int, repeats: int, seed: int = 0) -> dict:
    """Samples/s of every backend and mode for one configuration: the same ``batch`` points for all of them,
    ``repeats`` interleaved repetitions each (after one warm-up call).

    Returns the medians as ``samples_per_s`` etc., their min / median / max in ``spread`` (samples/s of
    each backend and mode, and the per-repetition speed-ups), and the configuration.
    """
    if repeats < 1:
        raise ValueError(f"repeats must be >= 1, got {repeats}")
    g = torch.Generator().manual_seed(seed)
    x = torch.rand(batch, 3, generator=g)
    encodings = {}
    for backend in BACKENDS:
        enc = HashGridEncoding(HashGridConfig(**{**config.__dict__, "backend": backend}))
        encodings[backend] = enc
    encodings["torch"].table.data.copy_(encodings["auto"].table.data)
    encodings["naive"].table.data.copy_(encodings["auto"].table.data)
    grad = torch.randn(batch, config.output_dim, generator=g)
    # mode by mode, the fast backend right before the naive one: each ratio pairs two neighbouring calls
    steps = {(b, m): _step(encodings[b], x, grad, m) for m in MODES for b in ("auto", "naive", "torch")}
    for run in steps.values():  # warm-up: extension load, allocator, OpenMP pool
        run()
    times: dict[tuple[str, str], list[float]] = {key: [] for key in steps}
    for _ in range(repeats):  # interleaved, so that a busy spell of the machine hits every backend
        for key, run in steps.items():
            start = time.perf_counter()
            run()
            times[key].append(time.perf_counter() - start)
    rates = {key: _spread([batch / t for t in ts]) for key, ts in times.items()}
    speedups = {m: _spread([n / a for n, a in zip(times["naive", m], times["auto", m])]) for m in MODES}
    result = {
        "levels": config.levels, "features_per_level": config.features_per_level,
        "log2_hashmap_size": config.log2_hashmap_size, "base_resolution": config.base_resolution,
        "per_level_scale": config.per_level_scale, "params": encodings["auto"].table.numel(),
        "finest_resolution": encodings["auto"].layout.resolutions[-1],
        "dense_levels": encodings["auto"].layout.hashed.count(False),
        "backend": encodings["auto"].backend_for(x.device), "batch": batch, "repeats": repeats,
        # the headline figures: forward + backward w.r.t. the table (medians)
        "samples_per_s": rates["auto", "train"]["median"], "naive_samples_per_s": rates["naive", "train"]["median"],
        "speedup": speedups["train"]["median"],
        "forward_samples_per_s": rates["auto", "forward"]["median"],
        "naive_forward_samples_per_s": rates["naive", "forward"]["median"],
        "forward_speedup": speedups["forward"]["median"],
        "x_grad_samples_per_s": rates["auto", "train_x"]["median"],
        "naive_x_grad_samples_per_s": rates["naive", "train_x"]["median"],
        "x_grad_speedup": speedups["train_x"]["median"],
        "torch_samples_per_s": rates["torch", "train"]["median"],
        "torch_forward_samples_per_s": rates["torch", "forward"]["median"],
        "spread": {**{f"{b}_{m}_samples_per_s": rates[b, m] for b in BACKENDS for m in MODES},
                   **{f"{m}_speedup": speedups[m] for m in MODES}},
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
    parser.add_argument("--batch", type=int, default=65536, help="samples per call, every backend")
    parser.add_argument("--repeats", type=int, default=5, help="timed calls of every backend and mode")
    parser.add_argument("--configs", default="release,cpu,avatar_cpu_fast", help=f"comma-separated, from {sorted(CONFIGS)}")
    parser.add_argument("--fit-steps", type=int, default=0,
                        help="also train each configuration this many steps on a body-surface colour field")
    parser.add_argument("--fresh-build", action="store_true", help="time a first build of the C++ kernels")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(name)s: %(message)s")
    torch.set_num_threads(args.threads)

    report: dict = {"threads": args.threads, "batch": args.batch, "repeats": args.repeats}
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
        r = measure(CONFIGS[name], args.batch, args.repeats)
        if args.fit_steps > 0:
            r.update(fit_quality(CONFIGS[name], args.fit_steps))
        report["configs"][name] = r
        print(f"{name}: {r['levels']} levels x {r['features_per_level']}, 2^{r['log2_hashmap_size']} rows, "
              f"{r['params'] / 1e6:.2f} M params, backend {r['backend']}, batch {args.batch} for every backend, "
              f"{args.repeats} interleaved repetitions, {args.threads} threads; M samples/s min / median / max")
        spread = r["spread"]
        for label, mode in (("forward", "forward"), ("fwd+bwd (table)", "train"), ("fwd+bwd (table, x)", "train_x")):
            fast, naive, ratio = spread[f"auto_{mode}_samples_per_s"], spread[f"naive_{mode}_samples_per_s"], \
                spread[f"{mode}_speedup"]
            print(f"  {label:20s} {fast['min'] / 1e6:6.3f} / {fast['median'] / 1e6:6.3f} / {fast['max'] / 1e6:6.3f}   "
                  f"naive {naive['min'] / 1e6:6.3f} / {naive['median'] / 1e6:6.3f} / {naive['max'] / 1e6:6.3f}   "
                  f"x{ratio['min']:.1f} / x{ratio['median']:.1f} / x{ratio['max']:.1f}")
        torch_fwd, torch_train = spread["torch_forward_samples_per_s"], spread["torch_train_samples_per_s"]
        print(f"  torch backend        fwd {torch_fwd['median'] / 1e6:.3f} M/s, fwd+bwd {torch_train['median'] / 1e6:.3f} M/s"
              " (medians)")
        if "fit_psnr_db" in r:
            print(f"  fit: {r['fit_steps']} steps of {r['fit_batch']} in {r['fit_seconds']:.1f} s, "
                  f"held-out PSNR {r['fit_psnr_db']:.2f} dB")
    print(json.dumps(report))
    return report


if __name__ == "__main__":
    main()
