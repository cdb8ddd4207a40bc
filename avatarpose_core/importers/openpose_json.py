"""OpenPose's per-frame JSON keypoints (`<name>_keypoints.json`) and EasyMocap's `annots/<cam>/<frame>.json`.

OpenPose (`--write_json`): {"people": [{"pose_keypoints_2d": [x0, y0, c0, x1, ...], ...}, ...]}, pixels,
c = 0 for a joint not found; 75 values are BODY_25, 54 its 18-joint COCO model (mapped to BODY_25,
`avatarpose_core.body.joint_maps`). EasyMocap's annots: {"annots": [{"personID": i, "keypoints":
[[x, y, c] x 25], ...}], "height": H, "width": W}. Coordinates are OpenPose's pixels (pixel centres at
integers, as ours). Nothing is evaluated: the files are parsed with `json`.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from avatarpose_core.body.joint_maps import openpose18_to_body25
from avatarpose_core.capture import CaptureError, PersonKeypoints2D

from .errors import ImporterError

SKELETON = "body25"
_LAYOUTS = {75: 25, 54: 18}  # values per person -> joints


def _load(path: Path) -> object:
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ImporterError(f"{path}: cannot read keypoints ({exc})") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ImporterError(f"{path}: not valid JSON keypoints ({exc})") from None


def _person(values, path: Path, i: int, person_id: int = -1) -> PersonKeypoints2D:
    try:
        a = np.asarray(values, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise ImporterError(f"{path}: person {i}: keypoints are not a list of numbers") from None
    joints = _LAYOUTS.get(a.size)
    if joints is None:
        raise ImporterError(f"{path}: person {i}: {a.size} keypoint values; expected 75 (BODY_25) or "
                            f"54 (OpenPose COCO-18), as x, y, confidence per joint")
    xyc = a.reshape(joints, 3)
    if not np.isfinite(xyc).all():
        raise ImporterError(f"{path}: person {i}: keypoints contain NaN or infinity")
    present = xyc[:, 2] > 0
    points = np.where(present[:, None], xyc[:, :2], np.nan)
    scores = np.where(present, xyc[:, 2], 0.0)
    if joints == 18:
        points, scores = openpose18_to_body25(points, scores)
    try:
        return PersonKeypoints2D(points=points, scores=scores, skeleton=SKELETON, person_id=person_id)
    except CaptureError as exc:
        raise ImporterError(f"{path}: person {i}: {exc}") from None


def read_openpose_json(path: str | Path) -> list[PersonKeypoints2D]:
    """The people of one OpenPose JSON file as BODY_25 keypoints (person_id from `person_id` when >= 0).

    Raises:
        ImporterError: unreadable or malformed file; names it and the person.
    """
    path = Path(path)
    data = _load(path)
    people = data.get("people") if isinstance(data, dict) else None
    if not isinstance(people, list):
        raise ImporterError(f"{path}: not an OpenPose keypoints file (no \"people\" list)")
    out = []
    for i, person in enumerate(people):
        if not isinstance(person, dict) or "pose_keypoints_2d" not in person:
            raise ImporterError(f"{path}: person {i} has no \"pose_keypoints_2d\"")
        pid = person.get("person_id", -1)
        pid = pid[0] if isinstance(pid, list) and pid else pid
        pid = int(pid) if isinstance(pid, (int, float)) and not isinstance(pid, bool) and math.isfinite(pid) else -1
        out.append(_person(person["pose_keypoints_2d"], path, i, max(pid, -1)))
    return out


def read_easymocap_annots(path: str | Path) -> list[PersonKeypoints2D]:
    """The people of one EasyMocap annots file as BODY_25 keypoints (person_id from `personID`).

    Raises:
        ImporterError: unreadable or malformed file; names it and the person.
    """
    path = Path(path)
    data = _load(path)
    annots = data.get("annots") if isinstance(data, dict) else None
    if not isinstance(annots, list):
        raise ImporterError(f"{path}: not an EasyMocap annots file (no \"annots\" list)")
    out = []
    for i, person in enumerate(annots):
        if not isinstance(person, dict) or "keypoints" not in person:
            raise ImporterError(f"{path}: annot {i} has no \"keypoints\"")
        pid = person.get("personID", -1)
        pid = int(pid) if isinstance(pid, int) and not isinstance(pid, bool) and pid >= 0 else -1
        out.append(_person(person["keypoints"], path, i, pid))
    return out


def write_openpose_json(people: list[PersonKeypoints2D], path: str | Path) -> None:
    """Write BODY_25 people as an OpenPose JSON file (missing joints 0, 0, 0), as OpenPose does."""
    entries = []
    for person in people:
        if person.skeleton != SKELETON:
            raise ImporterError(f"{path}: OpenPose JSON needs body25 keypoints, got {person.skeleton!r}")
        xyc = np.where(person.valid[:, None], person.as_array(), 0.0).astype(np.float64)
        entries.append({"person_id": [int(person.person_id)], "pose_keypoints_2d": [round(float(v), 3) for v in xyc.reshape(-1)],
                        "face_keypoints_2d": [], "hand_left_keypoints_2d": [], "hand_right_keypoints_2d": []})
    Path(path).write_text(json.dumps({"version": 1.3, "people": entries}), encoding="utf-8")
