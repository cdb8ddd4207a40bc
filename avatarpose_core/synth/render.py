"""Render one view of the synthetic scene: the room once per camera, the people over it every frame.

Outputs what a camera sees (RGB) and what only the evaluation may see (per-pixel person instance and
depth). The room is static, so its fragments and shaded colours are computed once per camera
(`BackgroundView`) and each frame only rasterises the people into a copy of its z-buffer.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from avatarpose_core.cameras.camera import Camera
from avatarpose_core.synth.raster import Fragments, interpolate, project_vertices, rasterize, vertex_normals
from avatarpose_core.synth.texture import Lighting, PersonAppearance, Room, person_albedo, room_albedo

#: Instance id of pixels that show no person.
NO_PERSON = -1
#: People's face ids start here, above any room face id, so the two never collide in one buffer.
ROOM_FACE_LIMIT = 1 << 24


@dataclass(frozen=True)
class PersonMesh:
    """One posed person to draw.

    Attributes:
        vertices: (V, 3) posed world vertices. faces: (F, 3).
        canonical: (V, 3) the same vertices in the rest pose (where patterns are evaluated).
        region: (F,) clothing region per face (texture.face_regions). appearance: the person's look.
        normals: (V, 3) unit vertex normals of the posed mesh; None computes them (pass them when
            the same pose is drawn into several cameras).
    """

    vertices: np.ndarray
    faces: np.ndarray
    canonical: np.ndarray
    region: np.ndarray
    appearance: PersonAppearance
    normals: np.ndarray | None = None


@dataclass(frozen=True)
class BackgroundView:
    """The room as one camera sees it: fragments (face ids of the room) and linear RGB (H, W, 3)."""

    fragments: Fragments
    colour: np.ndarray


@dataclass(frozen=True)
class ViewRender:
    """One rendered view.

    Attributes:
        image: (H, W, 3) uint8 RGB.
        instance: (H, W) int16 index of the person seen at each pixel, NO_PERSON elsewhere.
        depth: (H, W) float32 camera depth of the nearest surface (people or room), +inf where none.
    """

    image: np.ndarray
    instance: np.ndarray
    depth: np.ndarray

    def person_mask(self, person: int) -> np.ndarray:
        """(H, W) bool pixels showing `person`."""
        return self.instance == person

    @property
    def union_mask(self) -> np.ndarray:
        """(H, W) bool pixels showing any person."""
        return self.instance != NO_PERSON


def render_background(camera: Camera, room: Room, lighting: Lighting) -> BackgroundView:
    """Rasterise and shade the room for one camera."""
    uv, z, valid = project_vertices(camera, room.vertices)
    frags = rasterize(uv, z, room.faces, camera.width, camera.height, valid=valid)
    colour = np.zeros((camera.height, camera.width, 3))
    hit = frags.covered
    if hit.any():
        points = interpolate(frags, room.faces, room.vertices, pixels=hit)
        face = frags.face[hit]
        colour[hit] = lighting.shade(room_albedo(room, room.material[face], points), room.normals[face])
    return BackgroundView(frags, colour)


def render_view(camera: Camera, background: BackgroundView, people: list[PersonMesh], lighting: Lighting,
                *, noise_sigma: float = 0.0, rng: np.random.Generator | None = None) -> ViewRender:
    """Draw the people over the room's z-buffer and shade them.

    Args:
        camera: the camera (with distortion); background: its room view.
        people: posed people; their list index is the instance id.
        lighting: the light.
        noise_sigma: std of additive Gaussian sensor noise in 8-bit levels (needs `rng`).
    Returns:
        The view.
    """
    frags = background.fragments.copy()
    offsets, offset = [], ROOM_FACE_LIMIT
    for person in people:
        offsets.append(offset)
        uv, z, valid = project_vertices(camera, person.vertices)
        rasterize(uv, z, person.faces, camera.width, camera.height, valid=valid, into=frags, face_offset=offset)
        offset += len(person.faces)
    colour = background.colour.copy()
    instance = np.full(frags.face.shape, NO_PERSON, np.int16)
    for k, (person, start) in enumerate(zip(people, offsets)):
        mine = (frags.face >= start) & (frags.face < start + len(person.faces))
        if not mine.any():
            continue
        instance[mine] = k
        canonical = interpolate(frags, person.faces, person.canonical, face_offset=start, pixels=mine)
        vn = person.normals if person.normals is not None else vertex_normals(person.vertices, person.faces)
        normals = interpolate(frags, person.faces, vn, face_offset=start, pixels=mine)
        normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-9)
        region = person.region[frags.face[mine] - start]
        colour[mine] = lighting.shade(person_albedo(person.appearance, region, canonical), normals)
    image = colour * 255.0
    if noise_sigma > 0:
        if rng is None:
            raise ValueError("noise_sigma > 0 needs an rng")
        image = image + rng.normal(0.0, noise_sigma, image.shape)
    image = np.clip(np.rint(image), 0, 255).astype(np.uint8)
    return ViewRender(image, instance, frags.depth)
