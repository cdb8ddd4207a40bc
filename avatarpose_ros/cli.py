"""The `refiner` entry point (what `ros2 run avatarpose_ros refiner` runs): parse, pick a transport, run.

    refiner --bag IN --out OUT [--stage init|full]   replay a bag into an output bag, then a summary
    refiner --dds [--domain N]                       live on plain DDS (no ROS install needed)
    refiner                                          the rclpy node (when ROS 2 is sourced)
    refiner play BAG [--domain N]                    publish a bag's topics over DDS at its rate
    refiner listen [--domain N]                      print what the refiner publishes over DDS
    refiner import FOLDER --out BAG                  a recording folder (EasyMocap, 4D Association) -> a bag
"""
from __future__ import annotations

import argparse
import importlib.util
import logging
import sys
from pathlib import Path

from .config import RefinerConfig
from .errors import InputUnusableError, RefinerError
from .exits import EXIT_TABLE, ExitStatus, signal_of, status_of_signal, stop_on_signals

EPILOG = """\
transports:
  --bag IN --out OUT   read a rosbag2 bag (MCAP or sqlite3), write the outputs to a new MCAP bag (with the
                       inputs too under --copy-inputs), print a summary (MPJPE against /groundtruth/people
                       when the bag has it) and write a picture OUT.png next to the output.
  --dds                subscribe to the ROS 2 topics over plain DDS (cyclonedds, ROS 2 wire format) and
                       publish the outputs there; no ROS install needed. Use --cameras to name the cameras.
  (neither)            run as a ROS 2 node through rclpy (ros2 run avatarpose_ros refiner
                       --ros-args --params-file config/refiner.yaml).
tools:
  refiner play BAG [--domain N] [--rate R]   publish a bag over DDS at its recorded rate (like ros2 bag play)
  refiner listen [--domain N] [--count N]    print the refiner's outputs received over DDS
  refiner import FOLDER --out BAG [--format auto|easymocap|4da] [--fps F]
                                             import a recording folder into a capture bag (docs/ros.md)
outputs: /avatarpose/people (avatarpose_msgs/SMPLPersonArray), /avatarpose/markers (visualization_msgs/
  MarkerArray), /tf (body_<id>, REP-155), /avatarpose/overlay (sensor_msgs/Image), /diagnostics.
  View them in Foxglove (config/foxglove_layout.json) or RViz (config/avatarpose.rviz); docs/ros.md.
""" + EXIT_TABLE


#: `refiner <tool> ...` subcommands -> their module in avatarpose_ros/tools
TOOLS = {"play": "play_bag", "listen": "listen", "import": "import_folder"}


def _cameras(text: str) -> list[str]:
    return [c.strip() for c in text.split(",") if c.strip()]


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="refiner", formatter_class=argparse.RawDescriptionHelpFormatter, epilog=EPILOG,
        description="AvatarPose refiner: multi-view 2D keypoints, images and masks in; tracked 3D people "
        "(SMPL parameters and skeletons) out, over ROS 2 bags, plain DDS or rclpy.")
    io = p.add_argument_group("transport")
    io.add_argument("--bag", metavar="IN", type=Path, help="replay this rosbag2 bag (MCAP or sqlite3) through the pipeline")
    io.add_argument("--out", metavar="OUT", type=Path, help="write the outputs to this new MCAP bag (never overwritten)")
    io.add_argument("--copy-inputs", action="store_true", help="also copy the input topics into the output bag")
    io.add_argument("--dds", action="store_true", help="run live over plain DDS (cyclonedds) instead of rclpy")
    io.add_argument("--domain", type=int, default=None, help="DDS domain id (default: ROS_DOMAIN_ID or 0)")
    io.add_argument("--duration", type=float, default=None, help="--dds: stop after this many seconds")
    io.add_argument("--idle-exit", type=float, default=None,
                    help="--dds: stop once no input arrived for this many seconds (after the first message)")
    io.add_argument("--loopback", action="store_true", help="--dds: stay on 127.0.0.1 (no multicast; tests, one machine)")
    io.add_argument("--no-progress", action="store_true", help="no progress bar")
    io.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    cfg = p.add_argument_group("parameters (override --config; see config/refiner.yaml)")
    cfg.add_argument("--config", type=Path, help="YAML parameters file (plain or ros__parameters layout)")
    cfg.add_argument("--stage", choices=("init", "full"), default=None,
                     help="init: initialisation only (default); full: init, then avatar-guided refinement")
    cfg.add_argument("--preset", default=None, help="init preset: default, or joints (no SMPL fit)")
    cfg.add_argument("--refine-preset", default=None,
                     help="refinement preset (stage full): cpu_fast (default), gpu_quality, preview")
    cfg.add_argument("--seed", type=int, default=None, help="seed of the refinement (deterministic runs)")
    cfg.add_argument("--cameras", type=_cameras, default=None, help="camera namespaces, comma-separated (cam0,cam1)")
    cfg.add_argument("--window", type=int, default=None, help="frames per processing window")
    cfg.add_argument("--stride", type=int, default=None, help="frames the window slides by")
    cfg.add_argument("--offline", action="store_true", default=None, help="the whole bag as one window (identities stitched over all of it)")
    cfg.add_argument("--slop", type=float, default=None, help="synchronisation slop, seconds")
    cfg.add_argument("--calibration", default=None, help="OpenCV intri.yml/extri.yml folder instead of camera_info+TF")
    cfg.add_argument("--keypoints-source", choices=("avatarpose", "hri"), default=None,
                     help="2D keypoints from our PersonKeypoints2DArray (default) or from ROS4HRI body detectors "
                     "(hri_msgs/Skeleton2D per body, REP-155 topics per camera namespace; docs/ros.md)")
    cfg.add_argument("--people-in", dest="people_in_topic", default=None,
                     help="an upstream tracker's SMPLPersonArray topic, used instead of keypoints")
    cfg.add_argument("--body-model", default=None, help="SMPL model file (default: the bundled open model)")
    cfg.add_argument("--device", default=None, help="torch device (cpu, cuda)")
    cfg.add_argument("--sensor-qos", choices=("sensor_data", "reliable"), default=None,
                     help="QoS of the image/mask/camera_info subscriptions (default: sensor_data, best effort)")
    return p


def load_config(args: argparse.Namespace) -> RefinerConfig:
    base = RefinerConfig.from_yaml(args.config) if args.config else RefinerConfig()
    return base.replace(stage=args.stage, preset=args.preset, refine_preset=args.refine_preset, seed=args.seed,
                        progress=None if args.no_progress else (True if args.stage == "full" else None),
                        cameras=args.cameras, window=args.window,
                        stride=args.stride, offline=args.offline, slop=args.slop, calibration=args.calibration,
                        people_in_topic=args.people_in_topic, keypoints_source=args.keypoints_source,
                        body_model=args.body_model, device=args.device,
                        sensor_qos=args.sensor_qos)


def print_summary(run) -> None:
    """The end-of-run summary of a bag run (stdout: this is the CLI's result)."""
    state = "interrupted" if run.interrupted else "stopped early" if run.error else "done"
    status = run.exit_status
    print(f"refiner {state}: {run.published}/{run.frames} frames, {run.people} person-frames, {run.tracks} tracks, "
          f"cameras {', '.join(run.cameras)}, {run.seconds:.1f} s ({run.published / max(run.seconds, 1e-9):.1f} frames/s, "
          f"start-up {run.startup_s:.1f} s)")
    for stage, score in run.scores.items():
        if score is None:
            print(f"  {stage}: no comparable /groundtruth/people in the bag")
        else:
            print(f"  {stage}: MPJPE {score.mpjpe_m * 1000:.1f} mm ({score.compared_on} joints) over {score.frames} frames; ground-truth people "
                  f"found {score.found}/{score.gt_people} (all found in {score.frames_all_found}/{score.frames} frames)")
        volume = getattr(run, "penetration", {}).get(stage)
        if volume is not None:
            print(f"  {stage}: interpenetration {volume:.1f} cm^3 per frame (volume shared by different people's meshes)")
    for warning in run.warnings:
        if warning not in run.lost:
            print(f"  warning: {warning}")
    if run.lost:
        print(f"  input salvaged: {run.lost_messages} input messages lost or unused" if run.lost_messages
              else "  input salvaged")
    for item in run.lost:
        print(f"  lost: {item}")
    if run.error:
        print(f"  error: {run.error}")
    if status == ExitStatus.NOTHING_USABLE:
        print("  nothing usable: no frame could be assembled from the input")
    print(f"  output bag: {run.output}")
    if run.picture:
        print(f"  picture:    {run.picture}")
    print(f"  view: foxglove-studio (open {run.output}, layout config/foxglove_layout.json), or "
          f"`ros2 bag play {run.output}` with `rviz2 -d config/avatarpose.rviz`")
    print(f"  exit status: {int(status)} ({status.name.lower().replace('_', ' ')}; refiner --help lists them)")


def _run_bag(args, config) -> int:
    from .transports.bag import run_bag
    if args.out is None:
        raise RefinerError("--bag needs --out OUT (the output bag to write)")
    run = run_bag(args.bag, args.out, config, copy_inputs=args.copy_inputs, progress=not args.no_progress)
    print_summary(run)
    return run.exit_status


def main(argv: list[str] | None = None) -> int:
    """Run the refiner; the exit status is one of `ExitStatus` (the table in `refiner --help`).

    SIGINT and SIGTERM unwind the run (partial outputs are finished, never left half-written), whatever
    disposition the parent process left: a background shell starts its children with SIGINT ignored.
    """
    with stop_on_signals():
        return _main(list(sys.argv[1:] if argv is None else argv))


def _main(argv: list[str]) -> int:
    if argv and argv[0] in TOOLS:
        module = importlib.import_module(f".tools.{TOOLS[argv[0]]}", __package__)
        return module.main(argv[1:])
    ros_args = argv[argv.index("--ros-args"):] if "--ros-args" in argv else []  # rclpy's, for the node
    args = build_parser().parse_args(argv[: len(argv) - len(ros_args)])
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.INFO,
                        format="%(levelname)s %(name)s: %(message)s")
    try:
        config = load_config(args)
        if args.bag is not None:
            return _run_bag(args, config)
        if args.out is not None:
            raise RefinerError("--out is for bag runs: give --bag IN too")
        if args.dds:
            from .transports.dds import run_dds
            return run_dds(config, domain=args.domain, duration=args.duration, loopback=args.loopback,
                           idle_exit=args.idle_exit)
        if importlib.util.find_spec("rclpy") is None:
            print("refiner: rclpy is not available (ROS 2 is not installed or not sourced), so the ROS node "
                  "cannot start.\n  - with ROS 2: source /opt/ros/<distro>/setup.bash, then `ros2 run avatarpose_ros "
                  "refiner`\n  - without ROS, live over DDS (ROS 2 wire format): refiner --dds --cameras cam0,cam1,...\n"
                  "  - on a recorded bag: refiner --bag IN --out OUT\nSee refiner --help and docs/ros.md.",
                  file=sys.stderr)
            return ExitStatus.USAGE
        from .transports.rclpy_node import main as node_main
        return node_main(ros_args)
    except InputUnusableError as exc:
        print(f"refiner: nothing usable in the input: {exc}", file=sys.stderr)
        return ExitStatus.NOTHING_USABLE
    except RefinerError as exc:
        print(f"refiner: error: {exc}", file=sys.stderr)
        return ExitStatus.ERROR
    except KeyboardInterrupt as exc:
        print("refiner: interrupted", file=sys.stderr)
        return status_of_signal(signal_of(exc))


if __name__ == "__main__":
    sys.exit(main())
