"""Batched, differentiable camera maths in torch (device-agnostic), matching `Camera` in numpy.

Shapes follow smplx's style: leading `...` batch dimensions broadcast between points and cameras, so
one call can project (C, N, 3) points into C cameras, or (N, 3) points into (C, 3, 3) cameras via
`X[None]`. Distortion is OpenCV plumb_bob (k1 k2 p1 p2 k3); `dist=None` means none.
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import torch

from avatarpose_core.cameras.camera import MIN_DEPTH, Camera
from avatarpose_core.cameras.errors import CalibrationError


def distort(xy: torch.Tensor, dist: torch.Tensor | None) -> torch.Tensor:
    """Distort normalised coordinates.

    Args:
        xy: (..., N, 2) undistorted normalised coordinates.
        dist: (..., 5) k1 k2 p1 p2 k3, or None.
    Returns:
        (..., N, 2) distorted normalised coordinates.
    """
    if dist is None:
        return xy
    k1, k2, p1, p2, k3 = (dist[..., i, None] for i in range(5))  # each (..., 1)
    x, y = xy[..., 0], xy[..., 1]
    r2 = x * x + y * y
    radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
    xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x)
    yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y
    return torch.stack([xd, yd], dim=-1)


def undistort(xy_d: torch.Tensor, dist: torch.Tensor | None, iterations: int = 10) -> torch.Tensor:
    """Invert `distort` by OpenCV's fixed-point iteration (cv2.undistortPoints runs 5 by default).

    Args:
        xy_d: (..., N, 2) distorted normalised coordinates.
        dist: (..., 5) or None.
    Returns:
        (..., N, 2) undistorted normalised coordinates.
    """
    if dist is None:
        return xy_d
    k1, k2, p1, p2, k3 = (dist[..., i, None] for i in range(5))
    xd, yd = xy_d[..., 0], xy_d[..., 1]
    x, y = xd, yd
    for _ in range(iterations):
        r2 = x * x + y * y
        icdist = 1.0 / (1.0 + r2 * (k1 + r2 * (k2 + r2 * k3)))
        dx = 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x)
        dy = p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y
        x = (xd - dx) * icdist
        y = (yd - dy) * icdist
    return torch.stack([x, y], dim=-1)


def world_to_camera(X: torch.Tensor, R: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
    """(..., N, 3) world points -> (..., N, 3) camera points, with R (..., 3, 3) and t (..., 3)."""
    return X @ R.transpose(-1, -2) + t[..., None, :]


def project_points(X: torch.Tensor, K: torch.Tensor, R: torch.Tensor, t: torch.Tensor,
                   dist: torch.Tensor | None = None) -> torch.Tensor:
    """Project world points to distorted pixels, differentiably in every argument.

    Args:
        X: (..., N, 3) world points (metres).
        K: (..., 3, 3) intrinsics.  R: (..., 3, 3) world -> camera.  t: (..., 3).
        dist: (..., 5) k1 k2 p1 p2 k3, or None.
    Returns:
        (..., N, 2) pixel coordinates. Depths are clamped at MIN_DEPTH, so points behind the camera
        give finite but meaningless pixels (mask them with the depth from `world_to_camera`), and, as
        in numpy, points beyond the distortion's fold land at wrong pixels (see `Camera.visible`).
    """
    Xc = world_to_camera(X, R, t)
    z = Xc[..., 2:3].clamp_min(MIN_DEPTH)
    xy = distort(Xc[..., :2] / z, dist)
    return xy @ K[..., :2, :2].transpose(-1, -2) + K[..., None, :2, 2]


def pixel_rays(K: torch.Tensor, R: torch.Tensor, t: torch.Tensor, dist: torch.Tensor | None,
               uv: torch.Tensor, iterations: int = 10) -> tuple[torch.Tensor, torch.Tensor]:
    """World rays through distorted pixels.

    Args:
        K, R, t, dist: as in `project_points`.
        uv: (..., N, 2) pixel coordinates (pixel centres at integers).
        iterations: fixed-point undistortion steps.
    Returns:
        origins (..., N, 3) (the camera centre) and unit directions (..., N, 3), in world.
    """
    Kinv = torch.linalg.inv(K)
    xy_d = uv @ Kinv[..., :2, :2].transpose(-1, -2) + Kinv[..., None, :2, 2]
    xy = undistort(xy_d, dist, iterations)
    d_cam = torch.cat([xy, torch.ones_like(xy[..., :1])], dim=-1)
    d = d_cam @ R  # rows are R^T d_cam
    d = d / d.norm(dim=-1, keepdim=True)
    center = -(R.transpose(-1, -2) @ t[..., :, None])[..., 0]  # (..., 3)
    return center[..., None, :].expand_as(d), d


@dataclass(frozen=True)
class CameraTensors:
    """A camera (or a stack of C cameras, leading dim C) as torch tensors for `project_points`/`pixel_rays`.

    K (..., 3, 3), R (..., 3, 3), t (..., 3), dist (..., 5), width/height in pixels.
    """

    K: torch.Tensor
    R: torch.Tensor
    t: torch.Tensor
    dist: torch.Tensor
    width: int
    height: int

    def project(self, X: torch.Tensor) -> torch.Tensor:
        return project_points(X, self.K, self.R, self.t, self.dist)

    def rays(self, uv: torch.Tensor, iterations: int = 10) -> tuple[torch.Tensor, torch.Tensor]:
        return pixel_rays(self.K, self.R, self.t, self.dist, uv, iterations)


def camera_tensors(camera: Camera | Sequence[Camera] | Mapping[str, Camera], device: torch.device | str = "cpu",
                   dtype: torch.dtype = torch.float32) -> CameraTensors:
    """Turn one Camera, or several of one image size (stacked along a leading dim C), into tensors."""
    if isinstance(camera, Camera):
        cams = [camera]
    else:
        cams = list(camera.values()) if isinstance(camera, Mapping) else list(camera)
    if not cams:
        raise CalibrationError("camera_tensors: no cameras given")
    sizes = {(c.width, c.height) for c in cams}
    if len(sizes) > 1:
        raise CalibrationError(f"camera_tensors: cameras {[c.name for c in cams]} differ in image size {sizes}")

    def stack(attr: str) -> torch.Tensor:
        a = np.stack([getattr(c, attr) for c in cams])
        a = a[0] if isinstance(camera, Camera) else a
        return torch.as_tensor(a, dtype=dtype, device=device)

    w, h = sizes.pop()
    return CameraTensors(K=stack("K"), R=stack("R"), t=stack("t"), dist=stack("dist"), width=w, height=h)
