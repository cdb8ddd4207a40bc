"""Message and bag I/O speed against plain baselines measured in the same run.

    python -m avatarpose_core.bench.rosmsg_io [--frames 200]

Image decode is compared with a plain array copy; BagWriter/BagReader with rosbags' raw Writer/AnyReader.
JSON on the last line.
"""
from __future__ import annotations

import argparse
import json
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import StoragePlugin, Writer

from avatarpose_core.rosmsg import (BagReader, BagWriter, compressed_to_rgb, get_typestore, image_to_rgb,
                                    rgb_to_compressed, rgb_to_image)

IMAGE = "sensor_msgs/msg/Image"
PERIOD_NS = 33_000_000


def best_ms(fn, repeats: int = 40) -> float:
    """Best of 5 batches, milliseconds per call."""
    fn()
    per_batch = max(1, repeats // 5)
    times = []
    for _ in range(5):
        start = time.perf_counter()
        for _ in range(per_batch):
            fn()
        times.append((time.perf_counter() - start) / per_batch)
    return min(times) * 1e3


def image_figures(rgb: np.ndarray) -> dict[str, float]:
    ts = get_typestore()
    rgb_msg, bgr_msg = (rgb_to_image(rgb, 0, "c", encoding=e) for e in ("rgb8", "bgr8"))
    raw = ts.serialize_cdr(rgb_msg, IMAGE)
    jpeg = rgb_to_compressed(rgb, 0, "c", fmt="jpeg")
    return {
        "copy_baseline_ms": best_ms(rgb.copy, 200),
        "rgb8_ms": best_ms(lambda: image_to_rgb(rgb_msg), 200),
        "bgr8_ms": best_ms(lambda: image_to_rgb(bgr_msg), 200),
        "cdr_plus_rgb8_ms": best_ms(lambda: image_to_rgb(ts.deserialize_cdr(raw, IMAGE)), 200),
        "jpeg_decode_ms": best_ms(lambda: compressed_to_rgb(jpeg), 20),
    }


def bag_figures(rgb: np.ndarray, frames: int, tmp: Path) -> dict[str, float]:
    ts = get_typestore()
    msgs = [rgb_to_image(rgb, i * PERIOD_NS, "cam0_optical_frame") for i in range(frames)]
    start = time.perf_counter()
    with Writer(tmp / "raw", version=8, storage_plugin=StoragePlugin.MCAP) as writer:
        conn = writer.add_connection("/cam0/image_raw", IMAGE, typestore=ts)
        for i, msg in enumerate(msgs):
            writer.write(conn, i * PERIOD_NS, ts.serialize_cdr(msg, IMAGE))
    raw_write = time.perf_counter() - start
    start = time.perf_counter()
    with BagWriter(tmp / "ours", typestore=ts) as bag:
        for i, msg in enumerate(msgs):
            bag.write("/cam0/image_raw", i * PERIOD_NS, msg)
    our_write = time.perf_counter() - start
    start = time.perf_counter()
    with AnyReader([tmp / "raw"]) as reader:
        n_raw = sum(1 for c, _, data in reader.messages() if reader.deserialize(data, c.msgtype) is not None)
    raw_read = time.perf_counter() - start
    start = time.perf_counter()
    with BagReader(tmp / "ours") as reader:
        n_ours = sum(1 for m in reader.messages() if image_to_rgb(m.msg) is not None)
    our_read = time.perf_counter() - start
    if n_raw != frames or n_ours != frames:
        raise RuntimeError(f"read back {n_raw} / {n_ours} of {frames} frames")
    return {"rosbags_write_s": raw_write, "bagwriter_write_s": our_write, "write_ratio": our_write / raw_write,
            "anyreader_read_s": raw_read, "bagreader_read_rgb_s": our_read, "read_ratio": our_read / raw_read}


def main(argv: list[str] | None = None) -> dict[str, float]:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--frames", type=int, default=200, help="640x480 rgb8 frames in the bag (default 200)")
    args = parser.parse_args(argv)
    rgb = np.random.default_rng(0).integers(0, 256, (480, 640, 3), dtype=np.uint8)
    tmp = Path(tempfile.mkdtemp(prefix="avatarpose_bench_"))
    try:
        figures = {**image_figures(rgb), **bag_figures(rgb, args.frames, tmp)}
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    figures = {k: round(v, 4) for k, v in figures.items()}
    for key, value in figures.items():
        print(f"{key:24s} {value}")
    print(json.dumps(figures))
    return figures


if __name__ == "__main__":
    main()
