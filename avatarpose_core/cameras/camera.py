"""A calibrated pinhole camera with OpenCV's 5-coefficient (plumb_bob) distortion, in numpy float64.

Conventions (docs/architecture.md): the camera frame is OpenCV's optical frame (x right, y down, z forward);
`R, t` map world to camera, `x_cam = R @ x_world + t`, metres. Pixel coordinates follow OpenCV: the centre
of pixel (col, row) is at (u, v) = (col, row), so the image covers [-0.5, W - 0.5] x [-0.5, H - 0.5].
"""
from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import cv2
import numpy as np

from avatarpose_core.cameras.errors import CalibrationError

#: Rotation matrices must satisfy |R R^T - I| and |det R - 1| below this to be accepted.
ORTHONORMAL_TOLERANCE = 1e-4
#: Depths at or below this are clamped before the perspective divide (avoids inf for points on the
#: camera plane; points behind the camera project to meaningless pixels, use `Camera.visible`).
MIN_DEPTH = 1e-9


def distort_normalized(xy: np.ndarray, dist: np.ndarray) -> np.ndarray:
    """Apply OpenCV plumb_bob distortion to normalised image coordinates.

    Args:
        xy: (N, 2) undistorted normalised coordinates (x/z, y/z).
        dist: (5,) k1 k2 p1 p2 k3.
    Returns:
        (N, 2) distorted normalised coordinates.
    """
    k1, k2, p1, p2, k3 = dist
    x, y = xy[:, 0], xy[:, 1]
    r2 = x * x + y * y
    radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
    xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x)
    yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y
    return np.stack([xd, yd], axis=1)


def nearest_rotation(R: np.ndarray) -> np.ndarray:
    """The rotation closest to a (3, 3) near-rotation (SVD projection onto SO(3)).

    Calibration files store R rounded to a few digits; projecting it makes `center`, `rays` and pose
    round trips (world_T_cam <-> R, t) exact.
    """
    U, _, Vt = np.linalg.svd(R)
    return U @ np.diag([1.0, 1.0, np.linalg.det(U @ Vt)]) @ Vt


def _as_points(X: np.ndarray, dim: int, what: str) -> np.ndarray:
    X = np.asarray(X, dtype=np.float64)
    if X.ndim == 1 and X.shape[0] == dim:
        X = X[None]
    if X.ndim != 2 or X.shape[1] != dim:
        raise ValueError(f"{what} must have shape (N, {dim}), got {X.shape}")
    return X


@dataclass(frozen=True, eq=False)
class Camera:
    """One calibrated camera. Arrays are stored as read-only float64 copies.

    Attributes:
        name: camera name, e.g. "cam0" (used in every error message).
        K: (3, 3) intrinsics [[fx, s, cx], [0, fy, cy], [0, 0, 1]].
        dist: (5,) distortion k1 k2 p1 p2 k3 (OpenCV plumb_bob); zeros for none.
        R: (3, 3) rotation world -> camera (within ORTHONORMAL_TOLERANCE of one; stored as the nearest
            exact rotation).
        t: (3,) translation world -> camera, metres.
        width, height: image size in pixels.
    """

    name: str
    K: np.ndarray
    dist: np.ndarray
    R: np.ndarray
    t: np.ndarray
    width: int
    height: int
    _center: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        def fail(what: str) -> CalibrationError:
            return CalibrationError(f"camera {self.name!r}: {what}")

        def array(value, shape: tuple[int, ...], label: str) -> np.ndarray:
            try:
                a = np.array(value, dtype=np.float64)
            except (TypeError, ValueError) as exc:
                raise fail(f"{label} is not numeric ({exc})") from None
            if a.shape != shape:
                if a.size == int(np.prod(shape)) and label != "dist":
                    a = a.reshape(shape)
                else:
                    raise fail(f"{label} must have shape {shape}, got {a.shape}")
            if not np.all(np.isfinite(a)):
                raise fail(f"{label} has non-finite values")
            a.setflags(write=False)
            return a

        if not isinstance(self.name, str) or not self.name:
            raise CalibrationError(f"camera name must be a non-empty string, got {self.name!r}")
        K = array(self.K, (3, 3), "K")
        if K[0, 0] <= 0 or K[1, 1] <= 0:
            raise fail(f"K focal lengths must be positive, got fx={K[0, 0]}, fy={K[1, 1]}")
        if K[1, 0] != 0 or K[2, 0] != 0 or K[2, 1] != 0 or K[2, 2] != 1:
            raise fail(f"K must be upper triangular with K[2,2] = 1, got {K.tolist()}")
        dist = array(self.dist, (5,), "dist")
        R = array(self.R, (3, 3), "R")
        err = max(np.abs(R @ R.T - np.eye(3)).max(), abs(np.linalg.det(R) - 1.0))
        if err > ORTHONORMAL_TOLERANCE:
            raise fail(f"R is not a rotation (orthonormality/determinant error {err:.3g})")
        if err > 1e-12:  # leave exact rotations bit-identical (copies and pickles compare equal)
            R = nearest_rotation(R)
            R.setflags(write=False)
        t = array(self.t, (3,), "t")
        for label in ("width", "height"):
            value = getattr(self, label)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value <= 0:
                raise fail(f"{label} must be a positive integer, got {value!r}")
            object.__setattr__(self, label, int(value))
        center = -R.T @ t
        center.setflags(write=False)
        for label, value in (("K", K), ("dist", dist), ("R", R), ("t", t), ("_center", center)):
            object.__setattr__(self, label, value)

    # --- geometry ----------------------------------------------------------------------------------
    @property
    def center(self) -> np.ndarray:
        """(3,) camera centre in world coordinates, `-R.T @ t`."""
        return self._center

    @property
    def projection_matrix(self) -> np.ndarray:
        """(3, 4) undistorted projection `K [R | t]`."""
        return self.K @ np.hstack([self.R, self.t[:, None]])

    @property
    def has_distortion(self) -> bool:
        return bool(np.any(self.dist != 0))

    def to_camera(self, X: np.ndarray) -> np.ndarray:
        """World points (N, 3) -> camera-frame points (N, 3)."""
        X = _as_points(X, 3, "X")
        return X @ self.R.T + self.t

    def project(self, X: np.ndarray) -> np.ndarray:
        """World points (N, 3) -> distorted pixel coordinates (N, 2).

        Equals cv2.projectPoints for zero skew (cv2 ignores K[0, 1]; we apply the full K).
        """
        Xc = self.to_camera(X)
        z = np.maximum(Xc[:, 2:3], MIN_DEPTH)
        xy = distort_normalized(Xc[:, :2] / z, self.dist)
        return xy @ self.K[:2, :2].T + self.K[:2, 2]

    def depth(self, X: np.ndarray) -> np.ndarray:
        """World points (N, 3) -> depth along the optical axis (N,)."""
        return self.to_camera(X)[:, 2]

    def in_image(self, uv: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """(N,) bool: pixel positions (N, 2) inside the image, shrunk by `margin` pixels on each side."""
        uv = _as_points(uv, 2, "uv")
        lo = -0.5 + margin
        return (
            (uv[:, 0] >= lo) & (uv[:, 0] <= self.width - 0.5 - margin)
            & (uv[:, 1] >= lo) & (uv[:, 1] <= self.height - 0.5 - margin)
        )

    def visible(self, X: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """(N,) bool: world points (N, 3) in front of the camera, inside its field of view and projecting
        inside the image.

        The field-of-view test matters with distortion: the distortion polynomial folds back beyond its
        valid range (Panoptic's lenses fold at ~60 degrees off axis), so `project` alone can place a point
        far outside the view inside the image.
        """
        X = _as_points(X, 3, "X")
        Xc = self.to_camera(X)
        z = Xc[:, 2]
        in_front = (z > MIN_DEPTH) & np.isfinite(X).all(1)
        r = np.linalg.norm(Xc[:, :2], axis=1) / np.where(in_front, z, 1.0)
        return in_front & (r <= self.fov_radius) & self.in_image(self.project(X), margin)

    @cached_property
    def fov_radius(self) -> float:
        """Largest undistorted normalised radius (tan of the off-axis angle) that can land in the image:
        a little beyond the image border's radius, and never past the fold of the radial distortion."""
        w, h = self.width, self.height
        s = np.linspace(0.0, 1.0, 65)
        border = np.concatenate([np.stack([s * w, np.zeros_like(s)], 1), np.stack([s * w, np.full_like(s, h)], 1),
                                 np.stack([np.zeros_like(s), s * h], 1), np.stack([np.full_like(s, w), s * h], 1)])
        border_radius = np.linalg.norm(self._undistort_normalized(border - 0.5, 50), axis=1).max()
        k1, k2, _, _, k3 = self.dist
        r = np.linspace(0.0, 20.0, 20001)
        slope = 1.0 + 3 * k1 * r**2 + 5 * k2 * r**4 + 7 * k3 * r**6  # d(r * radial(r)) / dr
        fold = r[np.argmax(slope <= 0)] if (slope <= 0).any() else np.inf
        if not np.isfinite(border_radius):  # undistortion diverged: the fold lies inside the image
            return float(fold)
        return float(min(1.05 * border_radius, fold))

    def undistort_points(self, uv: np.ndarray, iterations: int = 20) -> np.ndarray:
        """Distorted pixels (N, 2) -> undistorted pixels (N, 2) under the same K (cv2.undistortPoints, P=K).

        `iterations` is the number of OpenCV fixed-point steps (cv2.undistortPoints' default is 5, too
        few for strong distortion near the image corners).
        """
        xy = self._undistort_normalized(uv, iterations)
        return xy @ self.K[:2, :2].T + self.K[:2, 2]

    def rays(self, uv: np.ndarray, iterations: int = 20) -> tuple[np.ndarray, np.ndarray]:
        """Pixels (N, 2) -> world ray origins (N, 3) (the centre) and unit directions (N, 3)."""
        xy = self._undistort_normalized(uv, iterations)
        d_cam = np.hstack([xy, np.ones((len(xy), 1))])
        d = d_cam @ self.R  # rows are R.T @ d_cam
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        return np.broadcast_to(self.center, d.shape).copy(), d

    def _undistort_normalized(self, uv: np.ndarray, iterations: int) -> np.ndarray:
        uv = _as_points(uv, 2, "uv")
        Kinv = np.linalg.inv(self.K)
        xy = uv @ Kinv[:2, :2].T + Kinv[:2, 2]
        if not self.has_distortion or len(xy) == 0:
            return xy
        criteria = (cv2.TERM_CRITERIA_COUNT, int(iterations), 0.0)
        out = cv2.undistortPoints(xy.reshape(-1, 1, 2), np.eye(3), self.dist, criteria=criteria)
        return out.reshape(-1, 2).astype(np.float64)

    # --- variants ----------------------------------------------------------------------------------
    def resized(self, width: int, height: int) -> Camera:
        """The same camera for the image resized to (width, height).

        With pixel centres at integer coordinates, a pixel u maps to `(u + 0.5) * s - 0.5`, so
        `fx' = fx * sx`, `cx' = (cx + 0.5) * sx - 0.5` (likewise y); distortion is unchanged (it acts on
        normalised coordinates). Projecting with the result equals projecting and then rescaling.
        """
        if width <= 0 or height <= 0:
            raise CalibrationError(f"camera {self.name!r}: resized size must be positive, got {width}x{height}")
        sx, sy = width / self.width, height / self.height
        S = np.array([[sx, 0.0, 0.5 * sx - 0.5], [0.0, sy, 0.5 * sy - 0.5], [0.0, 0.0, 1.0]])
        return self.replace(K=S @ self.K, width=width, height=height)

    def replace(self, **changes) -> Camera:
        """A copy with some fields replaced (validated again)."""
        fields = dict(name=self.name, K=self.K, dist=self.dist, R=self.R, t=self.t,
                      width=self.width, height=self.height)
        fields.update(changes)
        return Camera(**fields)

    def world_transformed(self, new_T_old: np.ndarray) -> Camera:
        """The same camera expressed in another world frame, given the rigid (4, 4) map old -> new world.

        Used to bring a dataset's world (e.g. Panoptic's Y-down) into ours (Z up). Scale must be 1.
        """
        T = np.asarray(new_T_old, dtype=np.float64)
        if T.shape != (4, 4):
            raise CalibrationError(f"camera {self.name!r}: world transform must be (4, 4), got {T.shape}")
        # x_cam = R x_old + t,  x_old = A^T (x_new - b)  =>  x_cam = R A^T x_new + (t - R A^T b)
        A, b = T[:3, :3], T[:3, 3]
        R_new = self.R @ A.T
        return self.replace(R=R_new, t=self.t - R_new @ b)

    def __repr__(self) -> str:
        f = self.K
        return (f"Camera({self.name!r}, {self.width}x{self.height}, fx={f[0, 0]:.1f}, fy={f[1, 1]:.1f}, "
                f"center={np.round(self.center, 3).tolist()}, distorted={self.has_distortion})")

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Camera):
            return NotImplemented
        return (self.name == other.name and self.width == other.width and self.height == other.height
                and all(np.array_equal(getattr(self, k), getattr(other, k)) for k in ("K", "dist", "R", "t")))

    __hash__ = None  # type: ignore[assignment]

    def __reduce__(self):  # pickle/copy through the constructor, so arrays stay validated and read-only
        return (Camera, (self.name, self.K, self.dist, self.R, self.t, self.width, self.height))
