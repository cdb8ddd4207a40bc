"""Body model speed: forward and forward+backward at batch 2 and 32, against smplx's own forward.

    python -m avatarpose_core.bench.body_model [--model PATH] [--device cpu|cuda] [--repeats 30]

The baseline (smplx.SMPL.forward on the same buffers, which returns no joint transforms) runs in the
same process, interleaved call by call with ours (alternating which goes first), so the ratio is
meaningful on a shared machine: medians of `--repeats` calls each, the ratio the median of the
per-pair ratios, min / median / max in the JSON. JSON on the last line.
"""
from __future__ import annotations

import argparse
import json
import statistics
import time

import torch

from avatarpose_core.body.model import load_body_model


def _timed_ms(fn, device: torch.device) -> float:
    if device.type == "cuda":
        torch.cuda.synchronize()
    start = time.perf_counter()
    fn()
    if device.type == "cuda":
        torch.cuda.synchronize()
    return 1e3 * (time.perf_counter() - start)


def _interleaved_ms(fns: dict, repeats: int, device: torch.device) -> dict[str, list[float]]:
    """Milliseconds of each of `fns` per repetition, calling them in turn (a, b, a, b, ...) and alternating
    which goes first, so a busy spell of the machine hits both alike."""
    times: dict[str, list[float]] = {name: [] for name in fns}
    names = list(fns)
    for rep in range(repeats):
        for name in (names if rep % 2 == 0 else names[::-1]):
            times[name].append(_timed_ms(fns[name], device))
    return times


def _spread(values: list[float]) -> dict:
    v = sorted(values)
    return {"min": round(v[0], 3), "median": round(float(statistics.median(v)), 3), "max": round(v[-1], 3)}


def run(model_path: str | None, device: str, repeats: int) -> dict:
    dev = torch.device(device)
    body = load_body_model(model_path, device=dev)
    results: dict = {"model_id": body.model_id, "num_vertices": body.num_vertices, "device": str(dev),
                     "threads": torch.get_num_threads()}
    for batch in (2, 32):
        g = torch.Generator().manual_seed(batch)
        params = [t.to(dev).requires_grad_() for t in (
            torch.randn(batch, 10, generator=g), torch.randn(batch, 3, generator=g),
            0.3 * torch.randn(batch, 69, generator=g), torch.randn(batch, 3, generator=g))]

        def ours(backward: bool) -> None:
            out = body(*params)
            if backward:
                (out.vertices.sum() + out.joints.sum()).backward()

        def smplx_forward(backward: bool) -> None:
            out = body.smpl(betas=params[0], global_orient=params[1], body_pose=params[2], transl=params[3])
            if backward:
                (out.vertices.sum() + out.joints.sum()).backward()

        for backward in (False, True):
            for fn in (ours, smplx_forward):  # warm-up
                fn(backward)
            times = _interleaved_ms({"ours": lambda: ours(backward), "smplx": lambda: smplx_forward(backward)},
                                    repeats, dev)
            ratios = [a / b for a, b in zip(times["ours"], times["smplx"])]  # pairs of neighbouring calls
            key = f"batch{batch}_{'fwd_bwd' if backward else 'fwd'}"
            results[key] = {"ours_ms": round(statistics.median(times["ours"]), 3),
                            "smplx_ms": round(statistics.median(times["smplx"]), 3),
                            "ratio": round(statistics.median(ratios), 3),
                            "ours_ms_spread": _spread(times["ours"]), "smplx_ms_spread": _spread(times["smplx"]),
                            "ratio_spread": _spread(ratios)}
    return results


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--model", default=None, help="body model file (default: the bundled open model)")
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--repeats", type=int, default=30)
    parser.add_argument("--threads", type=int, default=0, help="torch CPU threads (0: torch's default)")
    args = parser.parse_args(argv)
    if args.threads:
        torch.set_num_threads(args.threads)
    results = run(args.model, args.device, args.repeats)
    for key, value in results.items():
        if isinstance(value, dict):
            r = value["ratio_spread"]
            print(f"{key:18s} ours {value['ours_ms']:8.2f} ms   smplx {value['smplx_ms']:8.2f} ms   "
                  f"ratio {value['ratio']:.2f} (min {r['min']:.2f}, max {r['max']:.2f})")
    print(json.dumps(results))


if __name__ == "__main__":
    main()
