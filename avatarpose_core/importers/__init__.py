"""Importers: recordings users already have -> a capture bag the refiner replays (`refiner import`).

- `easymocap`: EasyMocap / AvatarPose folders (intri.yml, extri.yml, OpenPose JSON or annots per frame,
  optional images or videos, optional masks).
- `fourda`: the 4D Association detection format (calibration.json, detection/<cam>.txt).
- `openpose_json`: the per-frame JSON readers (and a writer, for tests and conversions).
- `bag_import.import_to_bag`: detect the format, write the bag (through `rosmsg.capture_bag`), atomically.
"""
from .bag_import import FORMATS, ImportResult, detect_format, import_to_bag, open_folder
from .capture import ImportedCapture
from .errors import ImporterError

__all__ = ["FORMATS", "ImportResult", "ImportedCapture", "ImporterError", "detect_format", "import_to_bag",
           "open_folder"]
