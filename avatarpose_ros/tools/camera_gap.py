"""Frames kept when one camera goes silent mid-bag: a bag replay and the live pipeline, side by side.

    python -m avatarpose_ros.tools.camera_gap [--bag bags/handshake_18_01_19_01] [--camera cam1]
                                              [--start 0.3] [--end 0.7] [--timeouts 0.05,0.5]
                                              [--keep-images --preset default]

Every message of `--camera` stamped in the [start, end) fraction of the bag's frames is removed (images and
masks are dropped from the copy unless `--keep-images`: keypoints suffice, and with the "joints" preset
this is fast). The copy is then replayed with `run_bag` (the bag transport) and fed message by message, in the bag's order, to a
`RefinerPipeline` as the DDS transport feeds it, once per `camera_timeout` in `--timeouts`. Reports the
frames published out of those in the bag, the bag replay's MPJPE where the bag has ground truth, and,
where the diagnostics carry them, the views per frame.
Uses only interfaces that predate the change it measures, so it also runs against an older checkout
(PYTHONPATH=that checkout). JSON on the last line.
"""
from __future__ import annotations

import argparse
import json
import logging
import tempfile
from pathlib import Path

from avatarpose_core.rosmsg import BagReader, BagWriter
from avatarpose_core.rosmsg.qos import qos_name_of

REPO = Path(__file__).resolve().parents[2]


def cut_camera(src: Path, dst: Path, camera: str, start: float, end: float, keep_images: bool = False
               ) -> tuple[list[int], list[int]]:
    """Copy `src` to `dst` (keypoints only unless `keep_images`), without `camera`'s messages in the [start, end) fraction of its
    frames; returns (every frame stamp, the stamps removed)."""
    with BagReader(src) as reader:
        topics = reader.topics
        stamps = [s for _, _, s, _ in reader.messages([f"/{camera}/keypoints"])]
        gap = set(stamps[round(len(stamps) * start):round(len(stamps) * end)])
        kept = [(t, s, m) for t, _, s, m in reader.messages()
                if (keep_images or not t.endswith(("/image_raw", "/mask"))) and not (t.startswith(f"/{camera}/") and s in gap)]
    with BagWriter(dst) as writer:
        for name in sorted({t for t, _, _ in kept}):
            writer.add_topic(name, topics[name].msgtype, qos=next((q for q in map(qos_name_of, topics[name].qos) if q), None))
        for topic, stamp, msg in kept:
            writer.write(topic, stamp, msg)
    return stamps, sorted(gap)


def views_per_frame(diagnostics: list) -> list[int] | None:
    values = [{kv.key: kv.value for kv in st.values} for msg in diagnostics for st in msg.status]
    if not values or any("views_per_frame" not in v for v in values if "window" in v):
        return None
    return [int(n) for v in values if "window" in v for n in v["views_per_frame"].split(",")]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m avatarpose_ros.tools.camera_gap", description=__doc__.split("\n\n")[0])
    p.add_argument("--bag", type=Path, default=REPO / "bags" / "handshake_18_01_19_01")
    p.add_argument("--camera", default="cam1")
    p.add_argument("--start", type=float, default=0.3, help="start of the gap, as a fraction of the frames")
    p.add_argument("--end", type=float, default=0.7, help="end of the gap (exclusive), as a fraction")
    p.add_argument("--timeouts", default="0.05,0.5", help="camera_timeout values of the live runs, seconds")
    p.add_argument("--window", type=int, default=4, help="frames per window (and stride)")
    p.add_argument("--keep-images", action="store_true", help="keep images and masks in the copy (slower)")
    p.add_argument("--preset", default="joints", help="init preset (default: SMPL fit, scored against the truth)")
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.ERROR)
    from avatarpose_ros.config import RefinerConfig
    from avatarpose_ros.pipeline import RefinerPipeline
    from avatarpose_ros.transports.bag import run_bag

    config = RefinerConfig(preset=args.preset, window=args.window, stride=args.window)
    result: dict = {"bag": str(args.bag), "camera": args.camera}
    with tempfile.TemporaryDirectory() as tmp:
        cut = Path(tmp) / "cut"
        stamps, gap = cut_camera(args.bag, cut, args.camera, args.start, args.end, args.keep_images)
        result.update(frames=len(stamps), gap_frames=len(gap))
        run = run_bag(cut, Path(tmp) / "out", config, progress=False)
        with BagReader(run.output) as out:
            diags = [m for _, _, _, m in out.messages(["/diagnostics"])]
        score = run.scores.get(config.stage)
        result["bag_replay"] = {"published": run.published, "views_per_frame": views_per_frame(diags),
                                "mpjpe_mm": None if score is None else round(1e3 * score.mpjpe_m, 1)}
        cameras = run.cameras
        for timeout in [float(t) for t in args.timeouts.split(",") if t]:
            live_config = config.replace(cameras=cameras, use_images=False, use_masks=False, camera_timeout=timeout)
            sent = []
            pipeline = RefinerPipeline(live_config, lambda topic, _t, _s, msg: sent.append((topic, msg)),
                                       threaded=False, keep_results=True)
            with BagReader(cut) as reader:
                wanted = [t for t in pipeline.subscriptions() if t in reader.topics]
                for topic, _, _, msg in reader.messages(wanted):
                    pipeline.feed(topic, msg)
            pipeline.finish()
            result[f"live_timeout_{timeout:g}s"] = {
                "published": pipeline.stats.published,
                "views_per_frame": views_per_frame([m for t, m in sent if t == "/diagnostics"])}
    for key, value in result.items():
        if isinstance(value, dict):
            print(f"{key}: {value['published']} of {result['frames']} frames published")
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
