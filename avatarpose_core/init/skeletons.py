"""Conversions from detector skeletons (BODY_25, COCO-17) to the Shelf/Campus 14 joints.

Shelf's Bottom-Head and Top-Head have no detector counterpart; two fixed geometric rules from the field are
offered (world Z up, metres):

- "nose" (MVPose's COCO conversion): with S the shoulder centre and N the nose, Bottom-Head = S + (N-S)/2
  and Top-Head = S + (N-S) * (0.75, 0.75, 1.5).
- "ears" (4D Association's BODY_25 conversion): with E the ear centre, Bottom-Head = S + (E-S)/2 and
  Top-Head = Bottom-Head + 0.125 m along the facing direction + 0.145 m up, facing = (Bottom-Head - mid-hip)
  x (R-shoulder - L-shoulder), normalised.
A rule falls back to the other when its head points are missing.
"""
from __future__ import annotations

import numpy as np

from avatarpose_core.init.errors import InitError

#: Shelf-14 joints 0..11 (R-Ankle ... L-Wrist) as BODY_25 and COCO-17 indices.
BODY25_TO_SHELF12 = (11, 10, 9, 12, 13, 14, 4, 3, 2, 5, 6, 7)
COCO17_TO_SHELF12 = (16, 14, 12, 11, 13, 15, 10, 8, 6, 5, 7, 9)
HEAD_RULES = ("nose", "ears")
#: The long limbs as (parent, child) pairs, parents first: upper and lower arms and legs.
LIMB_CHAINS = {
    "body25": ((2, 3), (3, 4), (5, 6), (6, 7), (9, 10), (10, 11), (12, 13), (13, 14)),
    "coco17": ((6, 8), (8, 10), (5, 7), (7, 9), (12, 14), (14, 16), (11, 13), (13, 15)),
}
_FACE_FORWARD, _FACE_UP = 0.125, 0.145


def _head_nose(shoulders: np.ndarray, nose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    d = nose - shoulders
    return shoulders + 0.5 * d, shoulders + d * np.array([0.75, 0.75, 1.5])


def _head_ears(shoulders: np.ndarray, ears: np.ndarray, mid_hip: np.ndarray, r_shoulder: np.ndarray,
               l_shoulder: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    bottom = shoulders + 0.5 * (ears - shoulders)
    face = np.cross(bottom - mid_hip, r_shoulder - l_shoulder)
    face = face / np.maximum(np.linalg.norm(face, axis=-1, keepdims=True), 1e-9)
    top = bottom + _FACE_FORWARD * face + np.array([0.0, 0.0, _FACE_UP])
    return bottom, top


def to_shelf14(joints: np.ndarray, skeleton: str, head_rule: str = "nose") -> np.ndarray:
    """Shelf-14 joints from BODY_25 or COCO-17 joints.

    Args:
        joints: (..., J, 3) in metres, world Z up, NaN for missing; skeleton: "body25" or "coco17".
        head_rule: one of HEAD_RULES (see the module docstring).
    Returns:
        (..., 14, 3), NaN where a source joint is missing.
    """
    if head_rule not in HEAD_RULES:
        raise InitError(f"unknown head rule {head_rule!r}; expected one of {HEAD_RULES}")
    X = np.asarray(joints, dtype=np.float64)
    if skeleton == "body25":
        idx, nose, r_ear, l_ear, r_sh, l_sh = BODY25_TO_SHELF12, 0, 17, 18, 2, 5
        mid_hip = X[..., 8, :]
        mid_hip = np.where(np.isfinite(mid_hip), mid_hip, 0.5 * (X[..., 9, :] + X[..., 12, :]))
    elif skeleton == "coco17":
        idx, nose, r_ear, l_ear, r_sh, l_sh = COCO17_TO_SHELF12, 0, 4, 3, 6, 5
        mid_hip = 0.5 * (X[..., 11, :] + X[..., 12, :])
    else:
        raise InitError(f"no Shelf-14 conversion from skeleton {skeleton!r} (body25 or coco17)")
    if X.shape[-2:] != ({"body25": 25, "coco17": 17}[skeleton], 3):
        raise InitError(f"{skeleton} joints must have shape (..., {25 if skeleton == 'body25' else 17}, 3), "
                        f"got {X.shape}")
    out = np.empty(X.shape[:-2] + (14, 3))
    out[..., :12, :] = X[..., list(idx), :]
    shoulders = 0.5 * (X[..., r_sh, :] + X[..., l_sh, :])
    ears = 0.5 * (X[..., r_ear, :] + X[..., l_ear, :])
    nose_b, nose_t = _head_nose(shoulders, X[..., nose, :])
    ears_b, ears_t = _head_ears(shoulders, ears, mid_hip, X[..., r_sh, :], X[..., l_sh, :])
    first, second = ((nose_b, nose_t), (ears_b, ears_t)) if head_rule == "nose" else ((ears_b, ears_t),
                                                                                    (nose_b, nose_t))
    for k, (a, b) in enumerate(zip(first, second)):
        ok = np.isfinite(a).all(-1, keepdims=True)
        out[..., 12 + k, :] = np.where(ok, a, b)
    return out
