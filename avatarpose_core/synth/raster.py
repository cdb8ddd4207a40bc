"""A z-buffer triangle rasteriser (numba; numpy fallback) giving per-pixel face index, depth, barycentrics.

Why numba: measured here on 2 cores for 4 cameras x 16 frames x 2 people (~14k triangles) at 256x192,
a per-triangle numba loop rasterises a frame in about a millisecond, an order of magnitude under the
vectorised numpy tile rasteriser tried first (see `avatarpose_core.bench.synth_speed`). The kernel is
compiled once and cached on disk (`cache=True`, numba's cache directory), so only the first use pays
the ~2 s compilation (~1 s to load from the cache afterwards). Without numba the same rules run in
vectorised numpy (`raster_numpy`), 13-20x slower.

Conventions (those of `Camera.project`): the centre of pixel (col, row) is at (u, v) = (col, row); a pixel
is covered when its centre lies inside the triangle (edges shared by two triangles are covered by the
nearer one via the depth test; the top-left tie rule is not applied). Depth is the camera-frame z.
Barycentrics are perspective-correct (interpolated as b_i / z_i, renormalised), so attributes
interpolated with them are those of the 3D surface point seen by the pixel.

Lens distortion: vertices are projected with distortion and triangles drawn with straight edges in the
distorted image. This is exact at the vertices and good for small triangles (measured: a 5 cm body
edge at 3 m spans ~3.5 px at 256x192, and with k1 = -0.15 near the image corner the projected midpoint
is 0.002 px off the straight edge; a distorted sphere's silhouette matches ray casting but for
boundary pixels, see the tests). Triangles with a vertex behind the near plane, or beyond `max_radius` in normalised
coordinates (where the distortion polynomial folds back), are dropped rather than clipped: callers
subdivide large surfaces (the room of `texture.make_room`).
"""
from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from avatarpose_core.cameras.camera import Camera, distort_normalized
from avatarpose_core.synth.raster_numpy import raster_kernel_numpy

try:
    import numba
except ImportError:  # the numpy kernel does the same, 13-20x slower
    numba = None

log = logging.getLogger(__name__)
#: The kernels `rasterize(backend=...)` accepts; the default is the fastest installed.
BACKENDS = ("numba", "numpy") if numba is not None else ("numpy",)

#: Triangles with any vertex nearer than this (metres, camera z) are dropped.
NEAR_PLANE = 0.05


@dataclass(frozen=True)
class Fragments:
    """What one rasterisation pass saw at each pixel.

    Attributes:
        face: (H, W) int32 face index into the rasterised face list, -1 where nothing was drawn.
        depth: (H, W) float32 camera-frame z of the nearest surface, +inf where nothing was drawn.
        bary: (H, W, 3) float32 perspective-correct barycentrics of that face's vertices (0 where empty).
    """

    face: np.ndarray
    depth: np.ndarray
    bary: np.ndarray

    @staticmethod
    def empty(width: int, height: int) -> Fragments:
        return Fragments(np.full((height, width), -1, np.int32), np.full((height, width), np.inf, np.float32),
                         np.zeros((height, width, 3), np.float32))

    def copy(self) -> Fragments:
        return Fragments(self.face.copy(), self.depth.copy(), self.bary.copy())

    @property
    def covered(self) -> np.ndarray:
        """(H, W) bool: pixels where a face was drawn."""
        return self.face >= 0


def project_vertices(camera: Camera, vertices: np.ndarray, max_radius: float | None = None
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Project world vertices into a camera for rasterisation.

    Args:
        camera: the camera (its distortion is applied).
        vertices: (V, 3) world points, metres.
        max_radius: vertices whose undistorted normalised radius exceeds this are marked invalid; default
            (with distortion) 1.5 x the radius of the image corners, beyond which plumb_bob distortion may
            fold back; no limit without distortion.
    Returns:
        uv (V, 2) float64 distorted pixels, z (V,) float64 camera depth, valid (V,) bool.
    """
    Xc = camera.to_camera(vertices)
    z = Xc[:, 2]
    safe_z = np.where(z > NEAR_PLANE, z, 1.0)
    xy = Xc[:, :2] / safe_z[:, None]
    if max_radius is None and not camera.has_distortion:
        max_radius = np.inf  # no folding without distortion
    if max_radius is None:
        Kinv = np.linalg.inv(camera.K)
        corners = np.array([[-0.5, -0.5, 1], [camera.width - 0.5, -0.5, 1], [-0.5, camera.height - 0.5, 1],
                            [camera.width - 0.5, camera.height - 0.5, 1]]) @ Kinv.T
        max_radius = 1.5 * float(np.linalg.norm(corners[:, :2], axis=1).max())
    valid = (z > NEAR_PLANE) & (np.einsum("ij,ij->i", xy, xy) <= max_radius ** 2)
    if camera.has_distortion:
        xy = distort_normalized(xy, camera.dist)
    uv = xy @ camera.K[:2, :2].T + camera.K[:2, 2]
    return uv, z, valid


def _raster_kernel(uv, z, valid, faces, face_offset, face_out, depth_out, bary_out):  # pragma: no cover
    height, width = depth_out.shape
    for f in range(faces.shape[0]):
        i0, i1, i2 = faces[f, 0], faces[f, 1], faces[f, 2]
        if not (valid[i0] and valid[i1] and valid[i2]):
            continue
        x0, y0, x1, y1, x2, y2 = uv[i0, 0], uv[i0, 1], uv[i1, 0], uv[i1, 1], uv[i2, 0], uv[i2, 1]
        area = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0)
        if abs(area) < 1e-12:
            continue
        cmin = max(int(np.ceil(min(x0, x1, x2))), 0)
        cmax = min(int(np.floor(max(x0, x1, x2))), width - 1)
        rmin = max(int(np.ceil(min(y0, y1, y2))), 0)
        rmax = min(int(np.floor(max(y0, y1, y2))), height - 1)
        if cmin > cmax or rmin > rmax:
            continue
        inv_area = 1.0 / area
        iz0, iz1, iz2 = 1.0 / z[i0], 1.0 / z[i1], 1.0 / z[i2]
        for r in range(rmin, rmax + 1):
            py = float(r)
            for c in range(cmin, cmax + 1):
                px = float(c)
                b0 = ((x1 - px) * (y2 - py) - (x2 - px) * (y1 - py)) * inv_area
                b1 = ((x2 - px) * (y0 - py) - (x0 - px) * (y2 - py)) * inv_area
                b2 = 1.0 - b0 - b1
                if b0 < 0.0 or b1 < 0.0 or b2 < 0.0:
                    continue
                w0, w1, w2 = b0 * iz0, b1 * iz1, b2 * iz2
                iz = w0 + w1 + w2
                d = 1.0 / iz
                if d < depth_out[r, c]:
                    depth_out[r, c] = d
                    face_out[r, c] = f + face_offset
                    bary_out[r, c, 0] = w0 * d
                    bary_out[r, c, 1] = w1 * d
                    bary_out[r, c, 2] = w2 * d


if numba is not None:
    _raster_kernel = numba.njit(cache=True, nogil=True)(_raster_kernel)
else:
    log.warning("numba is not installed: rasterising with the numpy kernel (13-20x slower)")
_KERNELS = {"numba": _raster_kernel, "numpy": raster_kernel_numpy}


def rasterize(uv: np.ndarray, z: np.ndarray, faces: np.ndarray, width: int, height: int, *,
              valid: np.ndarray | None = None, into: Fragments | None = None, face_offset: int = 0,
              backend: str | None = None) -> Fragments:
    """Rasterise triangles with a z-buffer.

    Args:
        uv: (V, 2) pixel positions of the vertices (distorted, pixel-centre convention above).
        z: (V,) camera depth of the vertices, metres.
        faces: (F, 3) vertex indices.
        width, height: image size.
        valid: (V,) bool, vertices allowed in a drawn triangle (default: z > NEAR_PLANE).
        into: fragments to draw over (depth-tested against, updated in place); default a fresh buffer.
        face_offset: added to the face indices written (to tell apart meshes drawn into one buffer).
        backend: "numba" or "numpy" (same results); default the first of BACKENDS.
    Returns:
        The fragments (the same object as `into` when given).
    """
    uv = np.ascontiguousarray(uv, dtype=np.float64)
    z = np.ascontiguousarray(z, dtype=np.float64)
    faces = np.ascontiguousarray(faces, dtype=np.int64)
    if uv.ndim != 2 or uv.shape[1] != 2 or z.shape != (len(uv),):
        raise ValueError(f"uv must be (V, 2) and z (V,), got {uv.shape} and {z.shape}")
    if faces.ndim != 2 or faces.shape[1] != 3:
        raise ValueError(f"faces must be (F, 3), got {faces.shape}")
    if len(faces) and (faces.min() < 0 or faces.max() >= len(uv)):
        raise ValueError(f"faces index vertices outside 0..{len(uv) - 1}")
    if valid is None:
        valid = z > NEAR_PLANE
    valid = np.ascontiguousarray(valid, dtype=np.bool_) & (z > NEAR_PLANE)
    out = Fragments.empty(width, height) if into is None else into
    if out.depth.shape != (height, width):
        raise ValueError(f"target fragments are {out.depth.shape[::-1]}, expected {(width, height)}")
    backend = backend or BACKENDS[0]
    if backend not in BACKENDS:
        raise ValueError(f"rasteriser backend {backend!r} is not available; installed: {BACKENDS}")
    _KERNELS[backend](uv, z, valid, faces, int(face_offset), out.face, out.depth, out.bary)
    return out


def interpolate(fragments: Fragments, faces: np.ndarray, attributes: np.ndarray, *,
                face_offset: int = 0, pixels: np.ndarray | None = None) -> np.ndarray:
    """Interpolate per-vertex attributes at covered pixels.

    Args:
        fragments: the rasterisation result.
        faces: (F, 3) faces of the mesh drawn with `face_offset`.
        attributes: (V, C) per-vertex values.
        face_offset: the offset this mesh was drawn with.
        pixels: (H, W) bool, which pixels to interpolate (they must show this mesh); default all pixels
            showing a face of this mesh.
    Returns:
        (N, C) values at the selected pixels, in row-major order of `pixels`.
    """
    if pixels is None:
        f = fragments.face - face_offset
        pixels = (f >= 0) & (f < len(faces))
    local = fragments.face[pixels] - face_offset
    corner = faces[local]  # (N, 3)
    b = fragments.bary[pixels].astype(np.float64)  # (N, 3)
    return np.einsum("nk,nkc->nc", b, attributes[corner])


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted unit vertex normals.

    Args:
        vertices: (V, 3); faces: (F, 3) counter-clockwise seen from outside.
    Returns:
        (V, 3) unit normals (zero vectors for unused vertices).
    """
    v = vertices[faces]  # (F, 3, 3)
    fn = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
    idx = faces.reshape(-1)
    n = np.stack([np.bincount(idx, np.repeat(fn[:, c], 3), minlength=len(vertices)) for c in range(3)], axis=1)
    norm = np.linalg.norm(n, axis=1, keepdims=True)
    return np.divide(n, norm, out=np.zeros_like(n), where=norm > 0)
