"""Completing partly seen people: every joint of a tracked person gets a position and a confidence.

Triangulation leaves a joint empty in a frame where fewer than two views saw it (an arm hidden behind a
partner, a foot out of all but one image). A person's output still needs every joint, so the empty ones
are filled, each from its parent joint (a tree over the skeleton's bones, rooted at the hips), most
trusted source first:

1. temporal: the joint's offset from its parent in the nearest frame of the track where both were
   known, turned with the person's torso between the two frames;
2. skeleton: the bone of a standing template skeleton (arms hanging), turned with the torso and scaled
   to the person's size (the median ratio of their known bones to the template's).

The per-joint confidence says where a joint came from (`JOINT_CONFIDENCE`): triangulated in this frame
(0.5-1 by its summed inlier detection score), known without a measurement in this frame (held by the
tracker, interpolated over a short gap), or filled here. The SMPL fit weights every joint by its
confidence, so a filled joint only nudges the body model (which, left alone, would hold an unseen arm out
in its T-pose); published, the filled joints keep their low confidence.
"""
from __future__ import annotations

from collections import deque

import numpy as np

from avatarpose_core.body import get_joint_set

#: Confidence of a joint by where its position came from (a measured joint: 0.5 + 0.25 * min(support, 2)).
JOINT_CONFIDENCE = {"known": 0.4, "temporal": 0.25, "skeleton": 0.1}
#: Joints filled here have a confidence at most this.
FILLED_MAX = JOINT_CONFIDENCE["temporal"]

#: A standing person facing +y (right at +x), feet on the floor, metres: BODY_25 order.
_STANDING_BODY25 = np.array([
    [0.00, 0.08, 1.62], [0.00, 0.00, 1.45], [0.18, 0.00, 1.43], [0.22, 0.02, 1.15], [0.24, 0.06, 0.90],
    [-0.18, 0.00, 1.43], [-0.22, 0.02, 1.15], [-0.24, 0.06, 0.90], [0.00, 0.00, 0.95], [0.10, 0.00, 0.93],
    [0.11, 0.02, 0.50], [0.12, 0.00, 0.08], [-0.10, 0.00, 0.93], [-0.11, 0.02, 0.50], [-0.12, 0.00, 0.08],
    [0.03, 0.07, 1.66], [-0.03, 0.07, 1.66], [0.08, 0.00, 1.63], [-0.08, 0.00, 1.63], [-0.13, 0.14, 0.02],
    [-0.16, 0.12, 0.02], [-0.12, -0.05, 0.03], [0.13, 0.14, 0.02], [0.16, 0.12, 0.02], [0.12, -0.05, 0.03]])
#: COCO-17 joints as BODY_25 indices.
_COCO17_FROM_BODY25 = (0, 16, 15, 18, 17, 5, 2, 6, 3, 7, 4, 12, 9, 13, 10, 14, 11)
_ROOTS = {"body25": 8, "coco17": 11}
_TORSO = {"body25": (1, 2, 5, 8, 9, 12), "coco17": (5, 6, 11, 12)}


def standing_template(skeleton: str) -> np.ndarray:
    """(J, 3) joints of a standing person of `skeleton` ("body25" or "coco17")."""
    if skeleton == "body25":
        return _STANDING_BODY25.copy()
    if skeleton == "coco17":
        return _STANDING_BODY25[list(_COCO17_FROM_BODY25)].copy()
    raise ValueError(f"no standing template for skeleton {skeleton!r} (body25 or coco17)")


def joint_tree(skeleton: str) -> tuple[np.ndarray, list[int]]:
    """Parents (J,) (-1 at the root) over the skeleton's bones, and the joints root first."""
    js = get_joint_set(skeleton)
    neighbours: dict[int, list[int]] = {j: [] for j in range(len(js))}
    for a, b in js.bones:
        neighbours[a].append(b)
        neighbours[b].append(a)
    parents = np.full(len(js), -1)
    order, queue, seen = [], deque([_ROOTS[skeleton]]), {_ROOTS[skeleton]}
    while queue:
        j = queue.popleft()
        order.append(j)
        for k in sorted(neighbours[j]):
            if k not in seen:
                seen.add(k)
                parents[k] = j
                queue.append(k)
    return parents, order


def joint_confidence(joints: np.ndarray, support: np.ndarray) -> np.ndarray:
    """(..., J) confidence of known joints: measured (support > 0) 0.5-1, otherwise "known"; 0 where NaN."""
    known = np.isfinite(joints).all(-1)
    measured = 0.5 + 0.25 * np.minimum(np.nan_to_num(support), 2.0)
    return np.where(known, np.where(support > 0, measured, JOINT_CONFIDENCE["known"]), 0.0)


def _torso_rotations(x: np.ndarray, template: np.ndarray, skeleton: str) -> np.ndarray:
    """(F, 3, 3) template -> person rotations about z (people stand), from the floor-plane layout of the
    torso joints (2D Procrustes), of all known joints where fewer than two torso joints are known; frames
    with no heading take the nearest frame's."""
    torso = np.zeros(x.shape[1], dtype=bool)
    torso[list(_TORSO[skeleton])] = True
    known = np.isfinite(x).all(-1)                                     # (F, J)
    angle = np.full(len(x), np.nan)
    for f in np.nonzero(known.sum(-1) >= 2)[0]:
        use = known[f] & torso if (known[f] & torso).sum() >= 2 else known[f]
        a, b = template[use, :2], x[f, use, :2]
        a, b = a - a.mean(0), b - b.mean(0)
        cross = np.sum(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0])
        dot = np.sum(a * b)
        if np.hypot(cross, dot) > 1e-6:
            angle[f] = np.arctan2(cross, dot)
    good = np.nonzero(np.isfinite(angle))[0]
    if len(good) == 0:
        angle[:] = 0.0
    else:
        angle = angle[good[np.abs(np.arange(len(x))[:, None] - good[None]).argmin(1)]]
    c, s = np.cos(angle), np.sin(angle)
    R = np.zeros((len(x), 3, 3))
    R[:, 0, 0], R[:, 0, 1], R[:, 1, 0], R[:, 1, 1], R[:, 2, 2] = c, -s, s, c, 1.0
    return R


def complete_track(x: np.ndarray, conf: np.ndarray, present: np.ndarray, skeleton: str
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Fill every joint of one track in the frames where it is present.

    Args:
        x: (F, J, 3) joints, NaN where unknown; conf: (F, J) their confidences (`joint_confidence`);
        present: (F,) frames where the person exists; skeleton: "body25" or "coco17".
    Returns:
        (F, J, 3) joints with no NaN in present frames that hold at least one known joint, and (F, J)
        confidences (`JOINT_CONFIDENCE` for the filled joints).
    """
    x, conf = np.array(x, dtype=np.float64), np.array(conf, dtype=np.float64)
    rows = np.nonzero(present & np.isfinite(x).all(-1).any(-1))[0]
    if len(rows) == 0 or np.isfinite(x[rows]).all():
        return x, conf
    template = standing_template(skeleton)
    parents, order = joint_tree(skeleton)
    known0 = np.isfinite(x).all(-1)
    R = _torso_rotations(x, template, skeleton)
    bones = [(p, j) for j, p in enumerate(parents) if p >= 0]
    ratios = [np.linalg.norm(x[rows, j] - x[rows, p], axis=-1) / np.linalg.norm(template[j] - template[p])
              for p, j in bones]
    ratios = np.concatenate(ratios)
    ratios = ratios[np.isfinite(ratios)]
    scale = float(np.clip(np.median(ratios), 0.6, 1.4)) if len(ratios) else 1.0
    root = _ROOTS[skeleton]
    for f in rows[~known0[rows, root]]:                 # no root: from the known joint nearest it in the tree
        k = next(j for j in order if known0[f, j])
        both = np.nonzero(known0[:, root] & known0[:, k])[0]
        if len(both):
            g = both[np.abs(both - f).argmin()]
            x[f, root] = x[f, k] + R[f] @ R[g].T @ (x[g, root] - x[g, k])
            conf[f, root] = JOINT_CONFIDENCE["temporal"]
        else:
            x[f, root] = x[f, k] + R[f] @ (template[root] - template[k]) * scale
            conf[f, root] = JOINT_CONFIDENCE["skeleton"]
    for j in order:
        p = parents[j]
        if p < 0:
            continue
        miss = rows[~np.isfinite(x[rows, j]).all(-1)]
        if len(miss) == 0:
            continue
        both = np.nonzero(known0[:, j] & known0[:, p])[0]
        if len(both):                                   # R_f R_g^T (x_g,j - x_g,p) from the nearest frame g
            g = both[np.abs(both[None] - miss[:, None]).argmin(1)]
            offset = np.einsum("fij,fkj,fk->fi", R[miss], R[g], x[g, j] - x[g, p])
            conf[miss, j] = JOINT_CONFIDENCE["temporal"]
        else:
            offset = np.einsum("fij,j->fi", R[miss], template[j] - template[p]) * scale
            conf[miss, j] = JOINT_CONFIDENCE["skeleton"]
        x[miss, j] = x[miss, p] + offset
    return x, conf
