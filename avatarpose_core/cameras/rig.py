"""Synthetic camera rigs: a ring of cameras looking at a point, as studio captures are laid out."""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from avatarpose_core.cameras.camera import Camera
from avatarpose_core.cameras.errors import CalibrationError

WORLD_UP = np.array([0.0, 0.0, 1.0])


def look_at_rotation(position: np.ndarray, target: np.ndarray, up: np.ndarray = WORLD_UP) -> np.ndarray:
    """(3, 3) world -> camera rotation of an OpenCV camera at `position` looking at `target`, `up` up in the
    image (x right, y down, z towards the target)."""
    z = np.asarray(target, float) - np.asarray(position, float)
    z /= np.linalg.norm(z)
    x = np.cross(z, up)
    if np.linalg.norm(x) < 1e-9:
        raise CalibrationError(f"look_at_rotation: view direction {z.tolist()} is parallel to up {up.tolist()}")
    x /= np.linalg.norm(x)
    return np.stack([x, np.cross(z, x), z])


def pinhole_intrinsics(width: int, height: int, hfov_deg: float) -> np.ndarray:
    """(3, 3) K with square pixels, the given horizontal field of view, principal point at the image centre
    ((W - 1) / 2, (H - 1) / 2 with pixel centres at integers)."""
    if not 0.0 < hfov_deg < 180.0:
        raise CalibrationError(f"pinhole_intrinsics: horizontal FOV must be in (0, 180) degrees, got {hfov_deg}")
    f = 0.5 * width / np.tan(np.radians(hfov_deg) / 2.0)
    return np.array([[f, 0.0, (width - 1) / 2.0], [0.0, f, (height - 1) / 2.0], [0.0, 0.0, 1.0]])


def _distortions(n: int, distortion: float | Sequence[float] | None, rng: np.random.Generator) -> np.ndarray:
    if distortion is None:
        return np.zeros((n, 5))
    if np.isscalar(distortion):
        s = float(distortion)
        # barrel distortion of about the given k1 strength, varying a little per camera like real lenses
        k1 = -s * rng.uniform(0.8, 1.2, n)
        k2 = 0.5 * s * rng.uniform(0.5, 1.0, n)
        p = 1e-3 * s * rng.uniform(-1.0, 1.0, (n, 2))
        return np.column_stack([k1, k2, p, np.zeros(n)])
    d = np.asarray(distortion, dtype=np.float64)
    if d.shape != (5,):
        raise CalibrationError(f"camera_ring: distortion must be None, a strength or 5 coefficients, got {d.shape}")
    return np.tile(d, (n, 1))


def camera_ring(n: int, radius: float = 3.5, height: float = 1.6, target: Sequence[float] = (0.0, 0.0, 1.0),
                width: int = 256, height_px: int = 192, hfov_deg: float = 60.0,
                distortion: float | Sequence[float] | None = None, seed: int = 0) -> dict[str, Camera]:
    """N cameras evenly spaced on a horizontal circle around `target`, all looking at it (world Z up).

    Args:
        n: number of cameras, named cam0..cam{n-1}; cam0 sits on the +x side of the target, then
            counter-clockwise seen from above.
        radius: horizontal distance to the target (m).  height: camera height above the floor (m).
        target: the world point every camera looks at; it projects to the image centre.
        width, height_px: image size.  hfov_deg: horizontal field of view.
        distortion: None; 5 coefficients k1 k2 p1 p2 k3 for every camera; or a strength s giving each
            camera its own barrel distortion (k1 about -s, drawn with `seed`).
    """
    if n < 1 or radius <= 0:
        raise CalibrationError(f"camera_ring: need n >= 1 and radius > 0, got n={n}, radius={radius}")
    rng = np.random.default_rng(seed)
    target = np.asarray(target, dtype=np.float64)
    K = pinhole_intrinsics(width, height_px, hfov_deg)
    dists = _distortions(n, distortion, rng)
    cameras = {}
    for i in range(n):
        angle = 2.0 * np.pi * i / n
        position = np.array([target[0] + radius * np.cos(angle), target[1] + radius * np.sin(angle), height])
        R = look_at_rotation(position, target)
        cameras[f"cam{i}"] = Camera(name=f"cam{i}", K=K, dist=dists[i], R=R, t=-R @ position,
                                    width=width, height=height_px)
    return cameras
