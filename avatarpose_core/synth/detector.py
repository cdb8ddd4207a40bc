"""A 2D keypoint detector model: ground-truth keypoints degraded the way a real detector degrades them.

What a bottom-up detector (OpenPose BODY25) does to people in close contact, and what this model does:
- pixel noise proportional to the person's image height (Gaussian, plus a heavy-tailed outlier share);
- joints hidden behind the other person (read from the rendered depth / instance map) are dropped, get a
  low confidence, or are snapped onto the occluder's joint of the same kind;
- left/right swaps of whole limbs, occasional missed joints and missed people;
- confidences drawn from Beta distributions, lower for occluded and outlier joints.

The "real" level is calibrated on the real OpenPose detections of Shelf
(`python -m avatarpose_core.synth.calibrate_detector`, which prints real vs synthetic statistics).
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from avatarpose_core.body.joint_sets import get_joint_set
from avatarpose_core.cameras.camera import Camera
from avatarpose_core.capture.keypoints import PersonKeypoints2D
from avatarpose_core.synth.render import NO_PERSON, ViewRender


@dataclass(frozen=True)
class DetectorNoise:
    """Parameters of the detector model; probabilities are per joint per view unless stated.

    Attributes:
        pixel_sigma: std of the per-axis position noise, as a fraction of the person's image height
            (height = bounding-box height of the projected shoulders, hips, knees, ankles, elbows, wrists).
        wide_share, wide_factor: this share of joints has `wide_factor` x the noise (a scale mixture: real
            errors are heavier-tailed than one Gaussian; Shelf's median and 90th percentile need both).
        outlier_rate: share of joints placed far off (uniform direction, distance `outlier_scale` x height
            x U(0.3, 1)), with an outlier confidence.
        outlier_scale: see outlier_rate.
        miss_joint: a visible joint is not detected.
        occluded_drop: a joint hidden behind another person is not detected.
        occluded_snap: a hidden joint is detected on the occluder's joint of the same kind (either side).
        self_occlusion_margin: a joint is self-occluded when its own surface at its pixel is this much
            (metres) nearer than the joint; self-occluded joints get the occluded confidence only.
        swap_limb: per person, view and limb (arm, leg): its left and right joints are exchanged.
        miss_person: per person and view: the whole person is not detected.
        min_visible: a person with fewer joints inside the image than this is not detected.
        score_visible, score_occluded, score_outlier: Beta(a, b) of the confidences; None gives 1.
        clutter_rate: spurious people (`clutter.py`) per real person in a view, on average; 0: none.
        clutter_offset, clutter_offset_spread: a phantom lies this many person heights from its host
            (lognormal median and log-spread).
        clutter_keep: share of a phantom's joints detected in a view and frame.
        clutter_frames: mean life of a phantom in frames.
        clutter_ghost_share: share of phantoms seen, consistently, by two views (the rest by one).
        score_spurious: Beta(a, b) of the phantoms' confidences.
    """

    pixel_sigma: float = 0.0
    wide_share: float = 0.0
    wide_factor: float = 2.5
    outlier_rate: float = 0.0
    outlier_scale: float = 0.3
    miss_joint: float = 0.0
    occluded_drop: float = 0.0
    occluded_snap: float = 0.0
    self_occlusion_margin: float = 0.25
    swap_limb: float = 0.0
    miss_person: float = 0.0
    min_visible: int = 1
    score_visible: tuple[float, float] | None = None
    score_occluded: tuple[float, float] | None = None
    score_outlier: tuple[float, float] | None = None
    clutter_rate: float = 0.0
    clutter_offset: float = 0.4
    clutter_offset_spread: float = 0.5
    clutter_keep: float = 0.9
    clutter_frames: float = 10.0
    clutter_ghost_share: float = 0.0
    score_spurious: tuple[float, float] | None = None

    @staticmethod
    def level(name: str) -> DetectorNoise:
        """The named preset: "clean" (exact projections, confidence 1) or "real" (calibrated on Shelf)."""
        try:
            return LEVELS[name]
        except KeyError:
            raise ValueError(f"unknown detector noise level {name!r}; expected one of {sorted(LEVELS)}") from None

    def scaled(self, factor: float) -> DetectorNoise:
        """The same model with its noise and failure rates multiplied by `factor` (probabilities clipped)."""
        p = lambda x: float(min(1.0, x * factor))  # noqa: E731
        return replace(self, pixel_sigma=self.pixel_sigma * factor, outlier_rate=p(self.outlier_rate),
                       miss_joint=p(self.miss_joint), occluded_drop=p(self.occluded_drop),
                       occluded_snap=p(self.occluded_snap), swap_limb=p(self.swap_limb),
                       miss_person=p(self.miss_person), clutter_rate=self.clutter_rate * factor)


#: Presets. "real" was fitted by `python -m avatarpose_core.synth.calibrate_detector` on the Shelf OpenPose
#: BODY25 detections (5 views x 301 frames); synth/data/shelf_detector_stats.json holds the real figures.
LEVELS: dict[str, DetectorNoise] = {
    "clean": DetectorNoise(),
    "real": DetectorNoise(
        pixel_sigma=0.022, wide_share=0.3, wide_factor=2.5, outlier_rate=0.01, outlier_scale=0.3,
        miss_joint=0.02, occluded_drop=0.4, occluded_snap=0.2, swap_limb=0.02, miss_person=0.025,
        min_visible=4, score_visible=(7.0, 2.0), score_occluded=(3.0, 3.5), score_outlier=(2.5, 3.5),
        clutter_rate=0.85, clutter_offset=1.1, clutter_offset_spread=0.1, clutter_keep=0.9, clutter_frames=10.0,
        clutter_ghost_share=0.2, score_spurious=(3.4, 1.5)),
}


def _side(name: str) -> str:
    """"L", "R" or "" for a joint name of any of our joint sets (left_x, LElbow, L-Hip)."""
    if name.startswith(("left_", "L-")) or (len(name) > 1 and name[0] == "L" and name[1].isupper()):
        return "L"
    if name.startswith(("right_", "R-")) or (len(name) > 1 and name[0] == "R" and name[1].isupper()):
        return "R"
    return ""


def _mirrored(name: str) -> str:
    side = _side(name)
    if not side:
        return name
    if name.startswith(("left_", "right_")):
        return ("right_" if side == "L" else "left_") + name.split("_", 1)[1]
    return ("R" if side == "L" else "L") + name[1:]


def mirror_permutation(skeleton: str) -> np.ndarray:
    """(J,) index of each joint's left/right counterpart (itself for centre joints)."""
    names = get_joint_set(skeleton).names
    return np.array([names.index(_mirrored(n)) for n in names])


def limb_groups(skeleton: str) -> list[np.ndarray]:
    """Joint indices of the left arm and the left leg (foot points included); `mirror_permutation` gives
    the right limbs."""
    names = get_joint_set(skeleton).names
    out = []
    for words in (("shoulder", "elbow", "wrist"), ("hip", "knee", "ankle", "toe", "heel")):
        out.append(np.array([i for i, n in enumerate(names)
                             if _side(n) == "L" and any(w in n.lower() for w in words)], dtype=int))
    return out


def person_heights(uv: np.ndarray, skeleton: str) -> np.ndarray:
    """(P,) image height (pixels) of each person: bounding-box height of the limb joints (P, J, 2)."""
    names = get_joint_set(skeleton).names
    words = ("shoulder", "elbow", "wrist", "hip", "knee", "ankle")
    idx = [i for i, n in enumerate(names) if any(w in n.lower() for w in words) and "mid" not in n.lower()]
    v = uv[:, idx, 1]  # NaN rows (joints out of view) are ignored; a person with none gets -inf
    return np.fmax.reduce(v, axis=1, initial=-np.inf) - np.fmin.reduce(v, axis=1, initial=np.inf)


def _beta(rng: np.random.Generator, ab: tuple[float, float] | None, n: int) -> np.ndarray:
    return np.ones(n) if ab is None else rng.beta(ab[0], ab[1], n)


def detect(camera: Camera, keypoints: np.ndarray, render: ViewRender, skeleton: str, noise: DetectorNoise,
           rng: np.random.Generator) -> list[PersonKeypoints2D]:
    """Simulate one view's detections.

    Args:
        camera: the view's camera.
        keypoints: (P, J, 3) world keypoints of every person in `skeleton` order.
        render: the rendered view (its instance and depth maps decide occlusion).
        skeleton: joint set name ("coco17", "body25", ...).
        noise: the detector model.
        rng: randomness (one generator per view keeps scenes reproducible).
    Returns:
        One PersonKeypoints2D per detected person (person_id = the person's index), missing joints NaN
        with score 0.
    """
    P, J, _ = keypoints.shape
    flat = keypoints.reshape(-1, 3)
    uv = camera.project(flat).reshape(P, J, 2)
    depth = camera.depth(flat).reshape(P, J)
    inside = camera.visible(flat).reshape(P, J)
    heights = np.maximum(person_heights(np.where(inside[..., None], uv, np.nan), skeleton), 1.0)
    mirror = mirror_permutation(skeleton)
    limbs = limb_groups(skeleton)
    H, W = render.instance.shape
    out = []
    for p in range(P):
        if inside[p].sum() < noise.min_visible or rng.uniform() < noise.miss_person:
            continue
        col = np.clip(np.rint(uv[p, :, 0]).astype(int), 0, W - 1)
        row = np.clip(np.rint(uv[p, :, 1]).astype(int), 0, H - 1)
        seen_by = render.instance[row, col]
        seen_depth = render.depth[row, col]
        by_other = inside[p] & (seen_by != NO_PERSON) & (seen_by != p) & (seen_depth < depth[p])
        by_self = inside[p] & (seen_by == p) & (seen_depth < depth[p] - noise.self_occlusion_margin)
        h = heights[p]
        sigma = noise.pixel_sigma * h * np.where(rng.uniform(size=J) < noise.wide_share, noise.wide_factor, 1.0)
        points = uv[p] + rng.normal(0.0, 1.0, (J, 2)) * sigma[:, None]
        scores = _beta(rng, noise.score_visible, J)
        occluded_scores = _beta(rng, noise.score_occluded, J)
        scores = np.where(by_other | by_self, occluded_scores, scores)
        # Outliers: far off, low confidence.
        outlier = rng.uniform(size=J) < noise.outlier_rate
        angle = rng.uniform(0, 2 * np.pi, J)
        dist = noise.outlier_scale * h * rng.uniform(0.3, 1.0, J)
        points = np.where(outlier[:, None], points + dist[:, None] * np.stack([np.cos(angle), np.sin(angle)], 1),
                          points)
        scores = np.where(outlier, _beta(rng, noise.score_outlier, J), scores)
        # Joints hidden by another person: snapped onto the occluder, or dropped.
        u = rng.uniform(size=J)
        snap = by_other & (u < noise.occluded_snap)
        drop = by_other & ~snap & (u < noise.occluded_snap + noise.occluded_drop)
        for j in np.flatnonzero(snap):
            q = seen_by[j]
            options = [k for k in {j, mirror[j]} if inside[q, k]]
            if not options:
                drop[j] = True
                continue
            k = min(options, key=lambda k: np.linalg.norm(uv[q, k] - uv[p, j]))
            points[j] = uv[q, k] + rng.normal(0.0, noise.pixel_sigma * h, 2)
        # Left/right swaps of whole limbs.
        for left in limbs:
            if len(left) and rng.uniform() < noise.swap_limb:
                right = mirror[left]
                points[left], points[right] = points[right].copy(), points[left].copy()
                scores[left], scores[right] = scores[right].copy(), scores[left].copy()
        missing = ~inside[p] | drop | (rng.uniform(size=J) < noise.miss_joint)
        points[missing] = np.nan
        scores = np.where(missing, 0.0, np.clip(scores, 1e-3, 1.0))
        out.append(PersonKeypoints2D(points.astype(np.float32), scores.astype(np.float32), skeleton, p))
    return out
