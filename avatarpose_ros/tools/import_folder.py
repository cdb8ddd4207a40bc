"""`refiner import FOLDER --out BAG`: a recording folder (EasyMocap / AvatarPose layout, or 4D Association
detections) -> a capture bag that `refiner --bag BAG --out OUT` replays.

    refiner import FOLDER --out BAG [--format auto|easymocap|4da] [--fps F] [--max-frames N] [--masks NAME]

The work is `avatarpose_core.importers.import_to_bag`; this only parses arguments and reports.
"""
from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

from avatarpose_core.importers import FORMATS, ImporterError, import_to_bag

EPILOG = """\
folder layouts:
  easymocap  intri.yml + extri.yml (or calibration/), openpose/<cam>/*_keypoints.json or annots/<cam>/*.json,
             optional images/<cam>/*.jpg|png or videos/<cam>.mp4, optional mask/<cam>/*.png
  4da        calibration.json + detection/<cam>.txt (4D Association's OpenPose candidates with PAFs)
The bag has /<cam>/keypoints, /<cam>/camera_info, /tf_static (and /<cam>/image_raw, /<cam>/mask where the
folder has them), one frame every 1/fps s. Then:  refiner --bag BAG --out OUT --stage init|full
"""


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="refiner import", epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter,
                                description="import a multi-view recording folder into a capture bag for the refiner")
    p.add_argument("folder", type=Path, help="the recording folder")
    p.add_argument("--out", type=Path, required=True, help="the bag to write (a new folder; never overwritten)")
    p.add_argument("--format", choices=FORMATS, default="auto", help="folder layout (default: detected)")
    p.add_argument("--fps", type=float, default=30.0, help="frame rate of the recording (stamps i / fps; default 30)")
    p.add_argument("--max-frames", type=int, default=None, help="import only the first N frames")
    p.add_argument("--masks", default=None, metavar="NAME",
                   help="easymocap: the mask folder under FOLDER (default: mask, masks, mask_gt or mask-schp)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    try:
        result = import_to_bag(args.folder, args.out, args.format, fps=args.fps, max_frames=args.max_frames,
                               masks=args.masks, progress=not args.no_progress)
    except ImporterError as exc:
        print(f"refiner import: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("refiner import: interrupted; nothing written", file=sys.stderr)
        return 130
    extras = [s for s, on in (("images", result.has_images), ("masks", result.has_masks)) if on]
    print(f"imported {result.source}: {result.frames} frames, cameras {', '.join(result.cameras)}, "
          f"{result.skeleton} keypoints{', ' + ' and '.join(extras) if extras else ' (no images: init stage only)'}, "
          f"{result.seconds:.1f} s")
    for original, name in result.renamed.items():
        print(f"  camera {original!r} is /{name} in the bag (a ROS namespace starts with a letter and holds only "
              "letters, digits and _)")
    print(f"  bag: {result.output}")
    print(f"  next: refiner --bag {result.output} --out {result.output}_people --stage "
          f"{'full' if result.has_images and result.has_masks else 'init'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
