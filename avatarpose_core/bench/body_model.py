"""Body model speed: forward and forward+backward at batch 2 and 32, against smplx's own forward.

    python -m avatarpose_core.bench.body_model [--model PATH] [--device cpu|cuda] [--repeats 30]

The baseline (smplx.SMPL.forward on the same buffers, which returns no joint transforms) runs in the
same process, interleaved, so the ratio is meaningful on a shared machine. JSON on the last line.
"""
from __future__ import annotations

import argparse
import json
import time

import torch

from avatarpose_core.body.model import load_body_model


def _median_ms(fn, repeats: int, device: torch.device) -> float:
    times = []
    for _ in range(repeats):
        if device.type == "cuda":
            torch.cuda.synchronize()
        start = time.perf_counter()
        fn()
        if device.type == "cuda":
            torch.cuda.synchronize()
        times.append(time.perf_counter() - start)
    return 1e3 * sorted(times)[len(times) // 2]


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
            ours_ms = _median_ms(lambda: ours(backward), repeats, dev)
            base_ms = _median_ms(lambda: smplx_forward(backward), repeats, dev)
            key = f"batch{batch}_{'fwd_bwd' if backward else 'fwd'}"
            results[key] = {"ours_ms": round(ours_ms, 3), "smplx_ms": round(base_ms, 3),
                            "ratio": round(ours_ms / base_ms, 3)}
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
            print(f"{key:18s} ours {value['ours_ms']:8.2f} ms   smplx {value['smplx_ms']:8.2f} ms   "
                  f"ratio {value['ratio']:.2f}")
    print(json.dumps(results))


if __name__ == "__main__":
    main()
