"""Loose clothing: the rendered people are the posed body pushed outwards, so that the cameras see a
surface the estimator's body model cannot reproduce exactly (rendering the very mesh it fits would
flatter every method that renders it).

The clothing is a per-vertex offset field, non-negative and smooth over the surface, applied along the
posed vertex normals: the ground-truth skeleton stays inside, and what is seen is a body in a loose
shirt (largest over the torso and hips), sleeves and trousers or a skirt that flares below the hips.
The field is built in the rest pose from the skinning weights (so any SMPL-format mesh works) and
varies per person: a sampled `ClothingStyle` and seeded low-frequency noise.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from avatarpose_core.synth.raster import vertex_normals
from avatarpose_core.synth.surface import smooth_on_mesh
from avatarpose_core.synth.texture import value_noise

# SMPL joints (docs/architecture.md order) whose skinned vertices a garment covers.
PELVIS = 0
TORSO = (3, 6, 9, 13, 14)  # spine1-3, collars
THIGHS = (1, 2)  # vertices skinned to the hips are the thighs
SHINS = (4, 5)  # ... to the knees, the shins
UPPER_ARMS = (16, 17)
FOREARMS = (18, 19)
#: Averaging steps over the mesh edges that turn the per-part field into a smooth one.
SMOOTHING_STEPS = 20


@dataclass(frozen=True)
class ClothingStyle:
    """How loose one person's clothes are, per body part, as fractions of the scene's amplitude.

    Attributes:
        torso, hips: shirt over the chest and back; over the pelvis (a loose hem).
        upper_arms, forearms: sleeves (forearms 0 with short sleeves).
        thighs, shins: trouser legs.
        flare: a skirt's extra offset, growing from the hips down to `skirt_length`; 0 for trousers.
        skirt_length: metres below the pelvis (rest pose) where the flare is largest and then ends.
        noise: relative amplitude of the low-frequency variation (folds, bagginess).
        noise_cell: its spatial scale, metres (rest pose). seed: seeds it.
    """

    torso: float
    hips: float
    upper_arms: float
    forearms: float
    thighs: float
    shins: float
    flare: float
    skirt_length: float
    noise: float
    noise_cell: float
    seed: int


def sample_style(rng: np.random.Generator, short_sleeves: bool = False) -> ClothingStyle:
    """A random style: loose shirt, looser hem, tighter sleeves and legs; a skirt for about 40 % of people."""
    torso = rng.uniform(0.7, 1.0)
    skirt = rng.uniform() < 0.4
    return ClothingStyle(
        torso=torso, hips=torso * rng.uniform(1.0, 1.3), upper_arms=rng.uniform(0.3, 0.6),
        forearms=0.0 if short_sleeves else rng.uniform(0.2, 0.4), thighs=rng.uniform(0.3, 0.6),
        shins=rng.uniform(0.2, 0.5), flare=rng.uniform(0.8, 1.5) if skirt else 0.0,
        skirt_length=rng.uniform(0.35, 0.5), noise=rng.uniform(0.3, 0.5), noise_cell=rng.uniform(0.15, 0.3),
        seed=int(rng.integers(2**31)))


def part_looseness(style: ClothingStyle) -> np.ndarray:
    """(24,) looseness of the vertices skinned to each SMPL joint (0: skin, hair, hands, feet)."""
    table = np.zeros(24)
    table[PELVIS] = style.hips
    table[list(TORSO)] = style.torso
    table[list(THIGHS)] = style.thighs
    table[list(SHINS)] = style.shins
    table[list(UPPER_ARMS)] = style.upper_arms
    table[list(FOREARMS)] = style.forearms
    return table


def _smoothstep(lo: float, hi: float, x: np.ndarray) -> np.ndarray:
    t = np.clip((x - lo) / (hi - lo), 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def clothing_offsets(amplitude: float, style: ClothingStyle, lbs_weights: np.ndarray, faces: np.ndarray,
                     rest_vertices: np.ndarray, rest_joints: np.ndarray) -> np.ndarray:
    """The outward offset of every vertex.

    Args:
        amplitude: metres; the typical offset over the torso (a skirt flares to up to about twice it).
        style: the person's clothes.
        lbs_weights: (V, 24) skinning weights. faces: (F, 3).
        rest_vertices: (V, 3), rest_joints: (24, 3) the person's rest pose (SMPL space: Y up).
    Returns:
        (V,) float64 offsets, >= 0 and smooth over the surface (0 everywhere for amplitude 0).
    """
    weights = np.asarray(lbs_weights, dtype=np.float64)
    base = weights @ part_looseness(style)
    below_pelvis = rest_joints[PELVIS, 1] - rest_vertices[:, 1]
    L = style.skirt_length
    skirt = _smoothstep(0.0, L, below_pelvis) * (1.0 - _smoothstep(L, L + 0.12, below_pelvis))
    legs = weights[:, list(THIGHS + SHINS)].sum(axis=1)
    base = base + style.flare * legs * skirt
    variation = 1.0 + style.noise * (2.0 * value_noise(rest_vertices, style.noise_cell, style.seed) - 1.0)
    offsets = amplitude * base * variation  # noise <= 0.5, so no factor is negative
    return np.maximum(smooth_on_mesh(offsets, faces, SMOOTHING_STEPS), 0.0)


def dress(vertices: np.ndarray, faces: np.ndarray, offsets: np.ndarray,
          normals: np.ndarray | None = None) -> np.ndarray:
    """The clothed surface: posed vertices (V, 3) moved by offsets (V,) along their unit normals (the
    posed mesh's vertex normals unless given)."""
    if normals is None:
        normals = vertex_normals(vertices, faces)
    return vertices + offsets[:, None] * normals
