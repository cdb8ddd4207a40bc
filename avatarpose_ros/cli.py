"""The `refiner` entry point (what `ros2 run avatarpose_ros refiner` runs): parse, pick a transport, run."""
from __future__ import annotations

import argparse
import sys


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="refiner",
        description="AvatarPose refiner: multi-view 2D keypoints, images and masks in; tracked 3D people "
        "(SMPL parameters and skeletons) out, over ROS 2 bags, plain DDS or rclpy.",
    )
    parser.add_argument("--bag", metavar="IN", help="replay this rosbag2 bag (MCAP or sqlite3) through the pipeline")
    parser.add_argument("--out", metavar="OUT", help="write the outputs to this MCAP bag")
    parser.add_argument("--stage", choices=("init", "full"), default="init",
                        help="init: initialisation only; full: avatar-guided refinement (default: %(default)s)")
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    print("refiner: the pipeline is not wired yet (see the ROS node suite issue)", file=sys.stderr)
    return 2 if args.bag is None else 2


if __name__ == "__main__":
    sys.exit(main())
