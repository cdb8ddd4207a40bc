"""Appearance of the synthetic people and room: clothing regions, procedural patterns, Lambertian shading.

Patterns are solid textures evaluated at the surface point each pixel sees, in the body's canonical
(rest-pose) space for people and in the world for the room, so they stick to the surface as it moves
(what the avatar stage needs to learn a consistent appearance). Regions come from the body model's
skinning weights (the joint with the largest summed weight over a face's vertices), so any SMPL-format
mesh works, with no vertex indices hard-coded.
"""
from __future__ import annotations

import colorsys
from dataclasses import dataclass

import numpy as np

# Clothing / skin regions, per face.
SKIN, HAIR, SHIRT, TROUSERS, SHOES = range(5)
REGION_NAMES = ("skin", "hair", "shirt", "trousers", "shoes")

#: Region of each of the 24 SMPL joints (docs/architecture.md joint order); elbows switch to SKIN for
#: short sleeves, and the head's upper back part becomes HAIR.
JOINT_REGION = np.array([
    TROUSERS, TROUSERS, TROUSERS, SHIRT, TROUSERS, TROUSERS, SHIRT, SHOES, SHOES, SHIRT, SHOES, SHOES,
    SKIN, SHIRT, SHIRT, SKIN, SHIRT, SHIRT, SHIRT, SHIRT, SKIN, SKIN, SKIN, SKIN])
ELBOWS = (18, 19)
HEAD, NECK = 15, 12

PATTERNS = ("stripes", "checks", "noise", "plain")

# Room materials, per face.
FLOOR, WALL = 0, 1


@dataclass(frozen=True)
class PersonAppearance:
    """Colours (RGB in [0, 1]) and patterns of one synthetic person.

    Attributes:
        skin, hair: (3,) colours.
        shirt: (2, 3) the two colours of the shirt pattern; shirt_pattern one of PATTERNS.
        trousers: (2, 3) two colours; trousers_pattern one of PATTERNS.
        shoes: (3,) colour.
        pattern_scale: period of stripes / size of checks / noise cell, metres (canonical space).
        short_sleeves: forearms show skin.
        seed: seeds the noise pattern.
    """

    skin: np.ndarray
    hair: np.ndarray
    shirt: np.ndarray
    shirt_pattern: str
    trousers: np.ndarray
    trousers_pattern: str
    shoes: np.ndarray
    pattern_scale: float
    short_sleeves: bool
    seed: int


def _hsv(h: float, s: float, v: float) -> np.ndarray:
    return np.array(colorsys.hsv_to_rgb(h % 1.0, s, v))


def sample_appearances(count: int, rng: np.random.Generator) -> list[PersonAppearance]:
    """`count` clearly distinct appearances: shirt hues spread evenly, different patterns per person."""
    hue0 = rng.uniform()
    patterns = rng.permutation(PATTERNS[:3])
    out = []
    for i in range(count):
        hue = hue0 + i / max(count, 1)
        skin = _hsv(rng.uniform(0.03, 0.09), rng.uniform(0.3, 0.6), rng.uniform(0.45, 0.95))
        hair = _hsv(rng.uniform(0.02, 0.12), rng.uniform(0.3, 0.8), rng.uniform(0.08, 0.45))
        shirt = np.stack([_hsv(hue, rng.uniform(0.55, 0.9), rng.uniform(0.6, 0.95)),
                          _hsv(hue + rng.uniform(0.3, 0.6), rng.uniform(0.1, 0.5), rng.uniform(0.75, 1.0))])
        trousers_hue = hue + 0.5 + rng.uniform(-0.1, 0.1)
        trousers = np.stack([_hsv(trousers_hue, rng.uniform(0.3, 0.7), rng.uniform(0.2, 0.5)),
                             _hsv(trousers_hue, rng.uniform(0.2, 0.5), rng.uniform(0.4, 0.7))])
        out.append(PersonAppearance(
            skin=skin, hair=hair, shirt=shirt, shirt_pattern=str(patterns[i % 3]), trousers=trousers,
            trousers_pattern="noise" if i % 2 else "plain", shoes=_hsv(rng.uniform(), 0.3, rng.uniform(0.1, 0.3)),
            pattern_scale=float(rng.uniform(0.06, 0.12)), short_sleeves=bool(i % 2),
            seed=int(rng.integers(2**31))))
    return out


def face_regions(lbs_weights: np.ndarray, faces: np.ndarray, rest_vertices: np.ndarray,
                 rest_joints: np.ndarray, short_sleeves: bool) -> np.ndarray:
    """Region of each face from the skinning weights.

    Args:
        lbs_weights: (V, 24) skinning weights. faces: (F, 3).
        rest_vertices: (V, 3) canonical vertices (SMPL space: Y up, facing +Z).
        rest_joints: (24, 3) canonical joints.
        short_sleeves: elbows (forearms) are skin.
    Returns:
        (F,) int region per face.
    """
    joint = np.asarray(lbs_weights)[faces].sum(axis=1).argmax(axis=1)  # (F,)
    table = JOINT_REGION.copy()
    if short_sleeves:
        table[list(ELBOWS)] = SKIN
    region = table[joint]
    centroid = rest_vertices[faces].mean(axis=1)
    head = rest_joints[HEAD]
    # Hair: the head's crown and back (above the eyes' height or behind the ears).
    hair = (joint == HEAD) & ((centroid[:, 1] > head[1] + 0.07) | (centroid[:, 2] < head[2] - 0.03)
                              & (centroid[:, 1] > rest_joints[NECK][1] + 0.04))
    region[hair] = HAIR
    return region


def value_noise(points: np.ndarray, cell: float, seed: int) -> np.ndarray:
    """Smooth seeded 3D value noise in [0, 1] (trilinear over a hashed lattice).

    Args:
        points: (N, 3); cell: lattice spacing (same units); seed: int.
    Returns:
        (N,) float64.
    """
    p = np.asarray(points, dtype=np.float64) / cell
    base = np.floor(p).astype(np.int64)
    frac = p - base
    frac = frac * frac * (3.0 - 2.0 * frac)  # smoothstep
    out = np.zeros(len(p))
    for dx in (0, 1):
        for dy in (0, 1):
            for dz in (0, 1):
                corner = base + np.array([dx, dy, dz])
                h = (corner[:, 0] * 73856093) ^ (corner[:, 1] * 19349663) ^ (corner[:, 2] * 83492791) ^ (seed * 2654435761)
                h = (h ^ (h >> 13)) * 1274126177
                value = ((h ^ (h >> 16)) & 0xFFFF) / 65535.0
                weight = ((frac[:, 0] if dx else 1 - frac[:, 0]) * (frac[:, 1] if dy else 1 - frac[:, 1])
                          * (frac[:, 2] if dz else 1 - frac[:, 2]))
                out += weight * value
    return out


def _pattern(kind: str, colours: np.ndarray, points: np.ndarray, scale: float, seed: int) -> np.ndarray:
    """(N, 3) colours of a two-colour pattern at canonical points (N, 3)."""
    if kind == "stripes":
        t = (np.floor(points[:, 1] / (0.5 * scale)) % 2)[:, None]
    elif kind == "checks":
        t = (np.floor(points / scale).astype(np.int64).sum(axis=1) % 2)[:, None]
    elif kind == "noise":
        t = value_noise(points, scale, seed)[:, None]
    elif kind == "plain":
        t = 0.15 * value_noise(points, 0.5 * scale, seed)[:, None]
    else:
        raise ValueError(f"unknown pattern {kind!r}; expected one of {PATTERNS}")
    return colours[0] * (1.0 - t) + colours[1] * t


def person_albedo(appearance: PersonAppearance, region: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Albedo (N, 3) in [0, 1] of surface points of one person.

    Args:
        appearance: the person's look. region: (N,) region per point.
        points: (N, 3) canonical-space positions of the points (metres).
    """
    out = np.empty((len(region), 3))
    a = appearance
    grain = 0.92 + 0.08 * value_noise(points, 0.02, a.seed + 1)[:, None]  # fine texture everywhere
    solid = {SKIN: a.skin, HAIR: a.hair, SHOES: a.shoes}
    for r, colour in solid.items():
        sel = region == r
        out[sel] = colour
    for r, colours, kind in ((SHIRT, a.shirt, a.shirt_pattern), (TROUSERS, a.trousers, a.trousers_pattern)):
        sel = region == r
        if sel.any():
            out[sel] = _pattern(kind, colours, points[sel], a.pattern_scale, a.seed)
    return np.clip(out * grain, 0.0, 1.0)


@dataclass(frozen=True)
class Lighting:
    """Lambertian + ambient lighting: `albedo * (ambient + diffuse * max(0, n . towards_light))`."""

    towards_light: tuple[float, float, float] = (0.35, -0.45, 0.82)  # world, Z up: mostly from above
    ambient: float = 0.45
    diffuse: float = 0.6

    def shade(self, albedo: np.ndarray, normals: np.ndarray) -> np.ndarray:
        """albedo (N, 3), unit normals (N, 3) -> linear colour (N, 3) in [0, 1]."""
        light = np.asarray(self.towards_light, dtype=np.float64)
        light = light / np.linalg.norm(light)
        lambert = np.clip(normals @ light, 0.0, None)[:, None]
        return np.clip(albedo * (self.ambient + self.diffuse * lambert), 0.0, 1.0)


@dataclass(frozen=True)
class Room:
    """A static room mesh: a tiled floor at z = 0, four walls and a ceiling, finely subdivided (see raster.py on
    why large triangles are avoided). vertices (V, 3) world, faces (F, 3), material (F,), normals (F, 3)."""

    vertices: np.ndarray
    faces: np.ndarray
    material: np.ndarray
    normals: np.ndarray
    seed: int


def _grid(origin: np.ndarray, du: np.ndarray, dv: np.ndarray, nu: int, nv: int) -> tuple[np.ndarray, np.ndarray]:
    """A (nu x nv)-cell planar grid; faces wound counter-clockwise seen from du x dv."""
    i, j = np.meshgrid(np.arange(nu + 1), np.arange(nv + 1), indexing="ij")
    verts = origin + i.reshape(-1, 1) * du + j.reshape(-1, 1) * dv
    idx = np.arange((nu + 1) * (nv + 1)).reshape(nu + 1, nv + 1)
    a, b, c, d = idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]
    faces = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)])
    return verts, faces


def make_room(half_size: float = 6.0, height: float = 3.5, cell: float = 0.3, seed: int = 0) -> Room:
    """A square room centred on the origin, walls facing inwards."""
    n = int(round(2 * half_size / cell))
    nh = int(round(height / cell))
    s = 2 * half_size / n
    parts = [(_grid(np.array([-half_size, -half_size, 0.0]), np.array([s, 0, 0]), np.array([0, s, 0]), n, n),
              FLOOR, np.array([0.0, 0.0, 1.0]))]
    parts.append((_grid(np.array([-half_size, -half_size, height]), np.array([0, s, 0]), np.array([s, 0, 0]), n, n),
                  WALL, np.array([0.0, 0.0, -1.0])))  # ceiling
    h = height / nh
    up = np.array([0.0, 0.0, h])
    for k in range(4):
        angle = k * np.pi / 2
        c, si = np.cos(angle), np.sin(angle)
        inward = -np.array([c, si, 0.0])
        along = np.array([-si, c, 0.0])  # with `up`, along x up points along `inward`
        origin = -inward * half_size - along * half_size
        parts.append((_grid(origin, up, along * s, nh, n), WALL, inward))
    verts, faces, material, normals, offset = [], [], [], [], 0
    for (v, f), mat, normal in parts:
        verts.append(v)
        faces.append(f + offset)
        material.append(np.full(len(f), mat))
        normals.append(np.broadcast_to(normal, (len(f), 3)))
        offset += len(v)
    return Room(np.concatenate(verts), np.concatenate(faces), np.concatenate(material),
                np.concatenate(normals).copy(), seed)


def room_albedo(room: Room, material: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Albedo (N, 3) of room points (N, 3) of the given materials (N,): tiles with grout on the floor,
    soft seeded noise with a skirting band on the walls."""
    out = np.empty((len(points), 3))
    floor = material == FLOOR
    p = points[floor]
    tile = 0.5
    uv = p[:, :2] / tile
    grout = (np.abs(uv - np.round(uv)) < 0.03).any(axis=1)
    parity = (np.floor(uv).astype(np.int64).sum(axis=1) % 2)[:, None]
    base = np.array([0.62, 0.58, 0.52]) * (1 - parity) + np.array([0.42, 0.40, 0.38]) * parity
    base = base * (0.85 + 0.3 * value_noise(p, 0.15, room.seed)[:, None])
    base[grout] = [0.25, 0.25, 0.25]
    out[floor] = base
    wall = ~floor
    p = points[wall]
    n = value_noise(p, 0.4, room.seed + 7)[:, None]
    colour = np.array([0.55, 0.65, 0.72]) * (1 - n) + np.array([0.80, 0.76, 0.66]) * n
    colour[p[:, 2] < 0.15] = [0.3, 0.22, 0.18]
    out[wall] = colour
    return np.clip(out, 0.0, 1.0)
