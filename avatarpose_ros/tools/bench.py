"""Benchmark of the ROS layer on the sample bag: replay frames/s (start-up included) and live DDS latency.

    python -m avatarpose_ros.tools.bench [--bag bags/handshake_18_01_19_01] [--skip-dds] [--skip-replay]
                                         [--live-presets default,joints] [--loops 10] [--domain N]
                                         [--output-spreads 0,1]

Replay: `refiner --bag` in a fresh process (imports, body model and SMPL fits included), the wall time and
the MPJPE it reports; baseline in the same run: the core Initialiser alone on the same frames, in-process,
so the ratio shows what the transport costs.

Live, per init preset: three processes on loopback DDS (each run on its own domain id): the player
(`tools.play_bag --reliable --loop N --log`, the bag played N times back to back at its recorded rate,
30 frames/s), the refiner (`refiner --dds`, `--window` frames a window, 4 by default, stride the same)
and a separate subscriber (`tools.listen`). A window's end-to-end latency runs from the moment the player
hands the window's last input message to DDS (the last of the camera messages stamped with the window's
last frame) to the moment the subscriber has received all of the window's outputs (/avatarpose/people
and /avatarpose/markers of its frames); both clocks are `time.time_ns()` on this machine. Reported as
p50 / p99 / max over the windows, with the windows the refiner dropped (falling behind, `work_queue`)
counted apart, and beside it the refiner's own figure (window complete -> published, from its
diagnostics). `--output-spreads` repeats each live run per value of the refiner's `output_spread` (its
output pacing), so paced and unpaced latencies compare within one run. JSON on the last line.
"""
from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import threading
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
    from avatarpose_core.body import load_body_model
    from avatarpose_core.init.initialiser import InitConfig, Initialiser
    from avatarpose_core.rosmsg import read_capture_bag  # the plain reader, no refiner transport code
    capture = read_capture_bag(bag)
    cameras, frames = capture.cameras, capture.frames
    body = load_body_model()
    t0 = time.perf_counter()
    Initialiser(cameras, InitConfig(), body_model=body).process_window(frames)
    return {"initialiser_s": round(time.perf_counter() - t0, 2)}


DATA_OUTPUTS = ("/avatarpose/people", "/avatarpose/markers")
NOT_INPUTS = ("/tf_static", "/groundtruth/people")


def _percentiles(values: list[float]) -> dict:
    """p50 / p99 / max (linear interpolation between order statistics) and the count, milliseconds."""
    if not values:
        return {"n": 0, "p50": None, "p99": None, "max": None}
    v = sorted(values)

    def pct(q: float) -> float:
        k = (len(v) - 1) * q
        lo = int(k)
        return v[lo] + (v[min(lo + 1, len(v) - 1)] - v[lo]) * (k - lo)
    return {"n": len(v), "p50": round(pct(0.50), 1), "p99": round(pct(0.99), 1), "max": round(v[-1], 1)}


def end_to_end_latencies(sent: list[dict], received: list[dict], window: int) -> dict:
    """Per-window end-to-end latency (ms) from the player's log and the subscriber's messages.

    Args:
        sent: the player's `--log` records (topic, stamp_ns, published_ns) of every message it published.
        received: the subscriber's `listen --json` records (topic, stamp_ns, received_ns, status ...).
    Returns:
        `latency_ms` (p50/p99/max/n over the windows whose outputs arrived), `windows_published` (the
        refiner's diagnostics), `windows_in` (complete windows the player sent) and the list per window.
    """
    last_input: dict[int, int] = {}  # frame stamp -> when its last camera message was handed to DDS
    for rec in sent:
        if rec["topic"] not in NOT_INPUTS:   # the camera streams the refiner synchronises
            last_input[rec["stamp_ns"]] = max(rec["published_ns"], last_input.get(rec["stamp_ns"], 0))
    frame_stamps = sorted(last_input)
    out_at: dict[int, int] = {}       # frame stamp -> when its last data output arrived
    outputs: dict[int, set] = {}
    for rec in received:
        if rec["topic"] in DATA_OUTPUTS and rec.get("stamp_ns") is not None:
            out_at[rec["stamp_ns"]] = max(rec["received_ns"], out_at.get(rec["stamp_ns"], 0))
            outputs.setdefault(rec["stamp_ns"], set()).add(rec["topic"])
    windows = []
    for rec in received:
        if rec["topic"] != "/diagnostics" or rec.get("stamp_ns") not in last_input:
            continue
        for status in rec["status"]:
            if "window" not in status:
                continue
            end = rec["stamp_ns"]
            k = frame_stamps.index(end)
            stamps = frame_stamps[max(0, k + 1 - int(status["new_frames"])):k + 1]
            complete = all(outputs.get(st, set()) == set(DATA_OUTPUTS) for st in stamps)
            windows.append({"window": int(status["window"]), "last_frame_ns": end, "complete": complete,
                            "end_to_end_ms": (max(out_at[st] for st in stamps) - last_input[end]) / 1e6
                            if complete else None,
                            "refiner_ms": float(status["latency_ms"]),
                            "stage_ms": float(status.get("stage_init_ms", "nan")),
                            "queued_ms": float(status["queued_ms"])})
    done = [w for w in windows if w["complete"]]
    return {"latency_ms": _percentiles([w["end_to_end_ms"] for w in done]),
            "refiner_latency_ms": _percentiles([w["refiner_ms"] for w in done]),
            "stage_ms": _percentiles([w["stage_ms"] for w in done]),
            "windows_in": len(frame_stamps) // window, "windows_published": len(windows),
            "windows_incomplete": len(windows) - len(done), "windows": windows}


def _live(bag: Path, work: Path, domain: int, preset: str, loops: int, window: int, idle_exit: float = 5.0,
          output_spread: float | None = None) -> dict:
    """One live run on loopback DDS domain `domain`: player, refiner and subscriber as three processes
    (`output_spread`: the refiner's output pacing, default its config's)."""
    from avatarpose_ros.transports.dds_wire import LOOPBACK_XML
    (work / "dds.xml").write_text(LOOPBACK_XML)
    env = dict(os.environ, CYCLONEDDS_URI=(work / "dds.xml").as_uri(), PYTHONUNBUFFERED="1")
    env.pop("ROS_DOMAIN_ID", None)
    common = ["--domain", str(domain), "--loopback"]
    sent_log, received_log = work / f"sent_{preset}.jsonl", work / f"received_{preset}.jsonl"
    received_file = received_log.open("w")  # a file, not a pipe: a full pipe would stall the subscriber
    listen = subprocess.Popen([sys.executable, "-m", "avatarpose_ros.tools.listen", *common, "--json", "--depth", "1000",
                               "--timeout", "600"], env=env, stdout=received_file, text=True)
    refiner = subprocess.Popen([sys.executable, "-m", "avatarpose_ros.cli", "--dds", *common, "--cameras",
                                "cam0,cam1,cam2,cam3", "--window", str(window), "--stride", str(window),
                                "--sensor-qos", "reliable", "--preset", preset, "--idle-exit", str(idle_exit),
                                "--duration", "600", *_spread_config(work, output_spread)],
                               env=env, stderr=subprocess.PIPE, text=True)
    log_lines: list[str] = []
    matched = threading.Event()

    def read_log() -> None:  # keep the refiner's stderr drained, note when it sees the subscriber
        for line in refiner.stderr:
            log_lines.append(line)
            if "/avatarpose/people: 1 subscriber(s) matched" in line:
                matched.set()
    reader = threading.Thread(target=read_log, daemon=True)
    reader.start()
    try:
        if not matched.wait(timeout=90):
            raise SystemExit("live bench: the refiner never matched the subscriber:\n" + "".join(log_lines))
        subprocess.run([sys.executable, "-m", "avatarpose_ros.tools.play_bag", str(bag), *common, "--reliable",
                        "--wait-for", "1", "--wait", "60", "--loop", str(loops), "--log", str(sent_log)],
                       env=env, capture_output=True, timeout=600, check=True)
        refiner.wait(timeout=600)
        time.sleep(1.0)
    finally:
        listen.terminate()
        listen.wait(timeout=30)
        received_file.close()
        if refiner.poll() is None:
            refiner.kill()
        reader.join(timeout=10)
    sent = [json.loads(line) for line in sent_log.read_text().splitlines()]
    received = [json.loads(line) for line in received_log.read_text().splitlines() if line.startswith("{")]
    result = end_to_end_latencies(sent, received, window)
    result.update({"preset": preset, "window": window, "loops": loops, "domain": domain,
                   "dropped_windows": result["windows_in"] - result["windows_published"]})
    return result


def _spread_config(work: Path, output_spread: float | None) -> list[str]:
    if output_spread is None:
        return []
    config = work / f"spread_{output_spread:g}.yaml"
    config.write_text(f"output_spread: {output_spread}\n")
    return ["--config", str(config)]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m avatarpose_ros.tools.bench", description=__doc__.split("\n\n")[0])
    p.add_argument("--bag", type=Path, default=REPO / "bags" / "handshake_18_01_19_01")
    p.add_argument("--skip-dds", action="store_true")
    p.add_argument("--skip-replay", action="store_true")
    p.add_argument("--live-presets", default="default,joints",
                   help="init presets of the live runs, comma-separated (joints: no SMPL fit)")
    p.add_argument("--loops", type=int, default=10, help="passes of the 16-frame bag in each live run")
    p.add_argument("--window", type=int, default=4, help="frames per window (and stride) of the live runs")
    p.add_argument("--idle-exit", type=float, default=5.0,
                   help="seconds without input after which the live refiner finishes (after the last pass)")
    p.add_argument("--output-spreads", default="",
                   help="live runs per output_spread value, comma-separated (e.g. 0,1; default: the config's)")
    p.add_argument("--domain", type=int, default=150 + os.getpid() % 40,
                   help="DDS domain id of the first live run; each further run takes the next")
    args = p.parse_args(argv)
    if not (args.bag / "metadata.yaml").is_file() and not args.bag.is_file():
        p.error(f"no bag at {args.bag} (pass --bag; the sample bag is in the source tree's bags/)")
    result = {"cpus": os.cpu_count(), "load_1min": round(os.getloadavg()[0], 2)}
    with tempfile.TemporaryDirectory() as tmp:
        if not args.skip_replay:
            result["replay_init"] = _replay(args.bag, Path(tmp))
            result["baseline"] = _core_baseline(args.bag)
            result["replay_init"]["initialiser_share"] = round(
                result["baseline"]["initialiser_s"] / result["replay_init"]["wall_s"], 2)
        if not args.skip_dds:
            result["live_dds"] = {}
            spreads = [float(x) for x in args.output_spreads.split(",")] if args.output_spreads else [None]
            runs = [(preset, spread) for preset in args.live_presets.split(",") for spread in spreads]
            for k, (preset, spread) in enumerate(runs):
                live = _live(args.bag, Path(tmp), args.domain + k, preset, args.loops, args.window, args.idle_exit,
                             spread)
                lat = live["latency_ms"]
                name = preset if spread is None else f"{preset}, output_spread {spread:g}"
                print(f"live, preset {name}: end to end p50 {lat['p50']} ms, p99 {lat['p99']} ms, max {lat['max']} ms "
                      f"over {lat['n']} windows of {args.window} frames ({live['dropped_windows']} of {live['windows_in']} "
                      f"dropped); inside the refiner p50 {live['refiner_latency_ms']['p50']} ms")
                result["live_dds"][name] = {k2: v for k2, v in live.items() if k2 != "windows"}
                result["live_dds"][name]["per_window_end_to_end_ms"] = [
                    None if w["end_to_end_ms"] is None else round(w["end_to_end_ms"], 1) for w in live["windows"]]
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
