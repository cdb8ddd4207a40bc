"""Speed of the body-overlap measures on two people hugging: shared volume, penetration depths.

    python -m avatarpose_core.bench.interpenetration [--frames 4] [--push 0.03] [--repeats 10]

Makes the procedural hug (open body model, 7,000 vertices a person; the motion is made once and timed
apart), pushes the second person `--push` metres further towards the first along the line between the
pelvises, so that the bodies overlap, and times per frame pair (median over frames and repeats):
`shared_volume` at 1 cm and 5 mm columns with the numba kernel and with the numpy fallback,
`pair_penetration` (the fast probe the synthetic generator uses) and `measure_interpenetration`
(every vertex tested). The budget: shared volume at 1 cm well under 0.1 s a frame pair. JSON on the
last line.
"""
from __future__ import annotations

import argparse
import json
import time

import numpy as np

from avatarpose_core.body.interpenetration import measure_interpenetration, pair_penetration
from avatarpose_core.body.shared_volume import BACKENDS, shared_volume


def _median_ms(fn, pairs: list, repeats: int) -> float:
    times = []
    for a, b in pairs:
        for _ in range(repeats):
            start = time.perf_counter()
            fn(a, b)
            times.append(time.perf_counter() - start)
    return round(1e3 * float(np.median(times)), 3)


def hug_pairs(frames: int, push: float) -> tuple[list, np.ndarray, float]:
    """(vertices a, vertices b) per frame of the procedural hug pushed together, the faces, seconds taken."""
    from avatarpose_core.body import load_body_model
    from avatarpose_core.synth.motion import procedural_motion
    from avatarpose_core.synth.retarget import motion_joints, motion_vertices

    model = load_body_model()
    start = time.perf_counter()
    motion = procedural_motion("hug", people=2, frames=frames, seed=0, body_model=model)
    verts, joints = motion_vertices(motion, model), motion_joints(motion, model)
    seconds = time.perf_counter() - start
    pairs = []
    for t in range(frames):
        towards = joints[0, t, 0] - joints[1, t, 0]
        towards[2] = 0.0
        pairs.append((verts[0, t], verts[1, t] + push * towards / np.linalg.norm(towards)))
    return pairs, model.faces.numpy(), seconds


def run(frames: int, push: float, repeats: int) -> dict:
    pairs, faces, motion_s = hug_pairs(frames, push)
    results: dict = {"frames": frames, "push_m": push, "num_vertices": int(pairs[0][0].shape[0]),
                     "motion_s": round(motion_s, 2), "backends": list(BACKENDS)}
    start = time.perf_counter()
    shared_volume(list(pairs[0]), faces)  # numba: load from its cache or compile
    results["first_call_s"] = round(time.perf_counter() - start, 3)
    for backend in BACKENDS:
        for voxel in (0.01, 0.005):
            key = f"shared_volume_{backend}_{round(voxel * 1000)}mm"
            results[key + "_ms"] = _median_ms(lambda a, b: shared_volume([a, b], faces, voxel, backend), pairs,
                                              repeats)
            results[key + "_cm3"] = [round(shared_volume([a, b], faces, voxel, backend), 2) for a, b in pairs]
    results["pair_penetration_ms"] = _median_ms(lambda a, b: pair_penetration(a, b, faces), pairs, repeats)
    results["measure_interpenetration_ms"] = _median_ms(lambda a, b: measure_interpenetration(a, faces, b),
                                                        pairs, max(1, repeats // 5))
    results["max_depth_m"] = [round(pair_penetration(a, b, faces), 4) for a, b in pairs]
    return results


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--frames", type=int, default=4)
    parser.add_argument("--push", type=float, default=0.03, help="metres pushed into each other")
    parser.add_argument("--repeats", type=int, default=10, help="timed repeats per frame")
    args = parser.parse_args(argv)
    results = run(args.frames, args.push, args.repeats)
    for key, value in results.items():
        print(f"{key:36s} {value}")
    print(json.dumps(results))


if __name__ == "__main__":
    main()
