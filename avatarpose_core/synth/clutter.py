"""Spurious detections ("clutter"): people the ground truth does not hold, as a real detector reports them.

On Shelf, OpenPose lists 0.64 candidates per annotated joint that belong to no annotated person
(`detector_stats`); they come as whole skeletons (9.8 of the 12 limb joint types in a view that has any)
lying near the annotated people (median 0.53 person heights from the nearest annotated joint, 74% within
one height): people the annotation leaves out, half-seen passers-by. What fragments tracks is that such a
phantom persists over frames and is sometimes seen, consistently, by two views.

The model: a phantom is a real person's 3D skeleton turned about its vertical axis by a random angle (so
that it is not the same 2D skeleton where a view looks along the offset) and moved along the floor by
`offset` x 1.7 m (lognormal around `offset`, spread `offset_spread`) in a random direction, living
U(0.5, 1.5) x `frames` frames, seen by one view, or with probability `ghost_share` by two; in each of its
views and frames each joint is detected with probability `keep`, with the detector's pixel noise and
spurious-candidate scores. Phantoms are born at a steady pace (a random phase, not a Poisson count: short
captures then meet about the calibrated amount) so that a view holds `rate` phantoms per real person on
average. Rate, offset and keep were fitted against `python -m avatarpose_core.synth.calibrate_detector`
(its spurious figures: rate, joint types, scores within tolerance; distance reported beside);
`ghost_share` (0.2) cannot be read off 2D statistics and is an assumption.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from avatarpose_core.cameras.camera import Camera
from avatarpose_core.capture.keypoints import PersonKeypoints2D

PERSON_HEIGHT_M = 1.7


@dataclass(frozen=True)
class Phantom:
    """One spurious person: a copy of person `host` turned by `yaw` about its centre and moved by `offset`
    (3,) metres, seen by `views` during frames start .. start + length - 1."""
    host: int
    yaw: float
    offset: np.ndarray
    start: int
    length: int
    views: tuple[int, ...]

    def alive(self, t: int) -> bool:
        return self.start <= t < self.start + self.length


def plan_phantoms(noise, frames: int, cameras: int, people: int, rng: np.random.Generator) -> list[Phantom]:
    """The phantoms of a whole capture (births frame by frame; those alive at frame 0 already running).

    Args:
        noise: a DetectorNoise (its clutter_* fields); frames, cameras, people: the capture's sizes.
    """
    if noise.clutter_rate <= 0 or people == 0 or cameras == 0 or frames == 0:
        return []
    mean_views = 1.0 + (noise.clutter_ghost_share if cameras >= 2 else 0.0)
    # a view holds rate x people phantoms: births per frame x mean life x mean views / cameras
    births = noise.clutter_rate * people * cameras / (noise.clutter_frames * mean_views)
    out = []
    first = -int(np.ceil(1.5 * noise.clutter_frames))
    phase = rng.uniform()
    for t in range(first, frames):
        due = int(np.floor(births * (t - first + 1) + phase) - np.floor(births * (t - first) + phase))
        for _ in range(due):
            length = max(1, int(round(noise.clutter_frames * rng.uniform(0.5, 1.5))))
            if t + length <= 0:
                continue
            angle = rng.uniform(0, 2 * np.pi)
            dist = PERSON_HEIGHT_M * noise.clutter_offset * np.exp(noise.clutter_offset_spread * rng.normal())
            n_views = 2 if cameras >= 2 and rng.uniform() < noise.clutter_ghost_share else 1
            views = tuple(sorted(rng.choice(cameras, n_views, replace=False).tolist()))
            yaw = rng.uniform(0.5, 2 * np.pi - 0.5)
            out.append(Phantom(int(rng.integers(people)), yaw, dist * np.array([np.cos(angle), np.sin(angle), 0.0]),
                               max(t, 0), length + min(t, 0), views))
    return out


def phantom_detections(phantoms: list[Phantom], t: int, view: int, camera: Camera, keypoints: np.ndarray,
                       skeleton: str, noise, rng: np.random.Generator) -> list[PersonKeypoints2D]:
    """The detections of the phantoms alive at frame t in one view (person_id -1: nobody).

    Args:
        keypoints: (P, J, 3) world keypoints of the real people at frame t.
        noise: a DetectorNoise (pixel noise, spurious scores, clutter_keep).
    """
    from avatarpose_core.synth.detector import person_heights

    out = []
    for ph in phantoms:
        if not ph.alive(t) or view not in ph.views:
            continue
        host = keypoints[ph.host]
        centre = np.nanmean(host, axis=0) * np.array([1.0, 1.0, 0.0])
        c, s = np.cos(ph.yaw), np.sin(ph.yaw)
        X = (host - centre) @ np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]]) + centre + ph.offset
        uv = camera.project(X)
        inside = camera.visible(X)
        if inside.sum() < noise.min_visible:
            continue
        h = max(float(person_heights(np.where(inside[:, None], uv, np.nan)[None], skeleton)[0]), 1.0)
        points = uv + rng.normal(0.0, noise.pixel_sigma * h, uv.shape)
        a, b = noise.score_spurious if noise.score_spurious is not None else (1.0, 0.0)
        scores = rng.beta(a, b, len(X)) if b > 0 else np.ones(len(X))
        missing = ~inside | (rng.uniform(size=len(X)) >= noise.clutter_keep)
        if (~missing).sum() < noise.min_visible:
            continue
        points[missing] = np.nan
        scores = np.where(missing, 0.0, np.clip(scores, 1e-3, 1.0))
        out.append(PersonKeypoints2D(points.astype(np.float32), scores.astype(np.float32), skeleton, -1))
    return out
