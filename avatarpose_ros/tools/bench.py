"""Benchmark of the ROS layer on the sample bag: replay frames/s (start-up included) and live DDS latency.

    python -m avatarpose_ros.tools.bench [--bag bags/handshake_18_01_19_01] [--skip-dds]

Replay: `refiner --bag` in a fresh process (imports, body model and SMPL fits included), the wall time and
the MPJPE it reports; baseline in the same run: the core Initialiser alone on the same frames, in-process,
so the ratio shows what the transport costs. Live: three processes on loopback DDS (play --reliable,
refiner --dds, listen), per-window latency from the refiner's diagnostics. JSON on the last line.
"""
from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def _replay(bag: Path, work: Path) -> dict:
    t0 = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "avatarpose_ros.cli", "--bag", str(bag), "--out", str(work / "out"),
                           "--no-progress"], capture_output=True, text=True, timeout=600)
    wall = time.perf_counter() - t0
    if done.returncode != 0:
        raise SystemExit(f"refiner failed:\n{done.stdout}\n{done.stderr}")
    mpjpe = re.search(r"MPJPE ([0-9.]+) mm", done.stdout)
    frames = int(re.search(r"done: (\d+)/", done.stdout).group(1))
    print(done.stdout.strip())
    return {"frames": frames, "wall_s": round(wall, 2), "frames_per_s": round(frames / wall, 2),
            "mpjpe_mm": float(mpjpe.group(1)) if mpjpe else None}


def _core_baseline(bag: Path) -> dict:
    """The Initialiser alone on the bag's frames (what the init stage costs without any transport)."""
    sys.path.insert(0, str(REPO / "tests" / "ros"))
    from test_bag_replay import _bag_frames  # the independent reader of the replay test

    from avatarpose_core.body import load_body_model
    from avatarpose_core.init.initialiser import InitConfig, Initialiser
    cameras, frames, _ = _bag_frames(bag)
    body = load_body_model()
    t0 = time.perf_counter()
    Initialiser(cameras, InitConfig(), body_model=body).process_window(frames)
    return {"initialiser_s": round(time.perf_counter() - t0, 2)}


def _live(bag: Path, work: Path, domain: int, preset: str) -> dict:
    from avatarpose_ros.transports.dds_wire import LOOPBACK_XML
    (work / "dds.xml").write_text(LOOPBACK_XML)
    env = dict(os.environ, CYCLONEDDS_URI=(work / "dds.xml").as_uri(), PYTHONUNBUFFERED="1")
    common = ["--domain", str(domain), "--loopback"]
    listen = subprocess.Popen([sys.executable, "-m", "avatarpose_ros.tools.listen", *common, "--json", "--depth", "100",
                               "--timeout", "300"], env=env, stdout=subprocess.PIPE, text=True)
    refiner = subprocess.Popen([sys.executable, "-m", "avatarpose_ros.cli", "--dds", *common, "--cameras",
                                "cam0,cam1,cam2,cam3", "--window", "4", "--stride", "4", "--sensor-qos", "reliable",
                                "--preset", preset, "--idle-exit", "3", "--duration", "300"],
                               env=env, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:  # the refiner announces its people subscriber
            line = refiner.stderr.readline()
            if "subscriber(s) matched" in line or not line:
                break
        subprocess.run([sys.executable, "-m", "avatarpose_ros.tools.play_bag", str(bag), *common, "--reliable",
                        "--wait-for", "1", "--wait", "30"], env=env, capture_output=True, timeout=120, check=True)
        refiner.wait(timeout=300)
        time.sleep(1.0)
    finally:
        listen.terminate()
        out, _ = listen.communicate(timeout=30)
        if refiner.poll() is None:
            refiner.kill()
    msgs = [json.loads(line) for line in out.splitlines() if line.startswith("{")]
    diag = [s for m in msgs if m["topic"] == "/diagnostics" for s in m["status"]]
    people = [m for m in msgs if m["topic"] == "/avatarpose/people"]
    latency = sorted(float(s["latency_ms"]) for s in diag)
    assemble = sorted(float(s["assemble_ms"]) for s in diag)
    end_to_end = sorted(m["received_ns"] for m in people)
    return {"frames_received": len(people), "windows": len(diag),
            "window_latency_ms_p50": latency[len(latency) // 2] if latency else None,
            "window_latency_ms_max": latency[-1] if latency else None,
            "stage_ms_p50": sorted(float(s["stage_init_ms"]) for s in diag)[len(diag) // 2] if diag else None,
            "assemble_ms_p50": assemble[len(assemble) // 2] if assemble else None,
            "queued_ms": [float(s["queued_ms"]) for s in diag],
            "first_window_latency_ms": float(diag[0]["latency_ms"]) if diag else None,
            "publish_ms_p50": sorted(float(s["publish_ms"]) for s in diag)[len(diag) // 2] if diag else None,
            "received_span_s": round((end_to_end[-1] - end_to_end[0]) / 1e9, 3) if end_to_end else None}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m avatarpose_ros.tools.bench", description=__doc__.split("\n\n")[0])
    p.add_argument("--bag", type=Path, default=REPO / "bags" / "handshake_18_01_19_01")
    p.add_argument("--skip-dds", action="store_true")
    p.add_argument("--skip-replay", action="store_true")
    p.add_argument("--live-preset", default="joints", help="init preset of the live run (joints: no SMPL fit)")
    p.add_argument("--domain", type=int, default=150 + os.getpid() % 50)
    args = p.parse_args(argv)
    result = {"cpus": os.cpu_count(), "load_1min": round(os.getloadavg()[0], 2)}
    with tempfile.TemporaryDirectory() as tmp:
        if not args.skip_replay:
            result["replay_init"] = _replay(args.bag, Path(tmp))
            result["baseline"] = _core_baseline(args.bag)
            result["replay_init"]["initialiser_share"] = round(
                result["baseline"]["initialiser_s"] / result["replay_init"]["wall_s"], 2)
        if not args.skip_dds:
            result["live_dds"] = _live(args.bag, Path(tmp), args.domain, args.live_preset)
            result["live_dds"]["preset"] = args.live_preset
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
