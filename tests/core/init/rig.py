"""Synthetic cameras and BODY_25 people with known 3D joints, for the initialisation tests."""
import numpy as np
import torch

from avatarpose_core.cameras import Camera

#: A standing BODY_25 person facing +y (so its right is +x), metres, feet at z = 0.
_BODY25 = np.array([
    [0.00, 0.08, 1.62],   # 0 nose
    [0.00, 0.00, 1.45],   # 1 neck
    [0.18, 0.00, 1.43],  # 2 R shoulder
    [0.22, 0.02, 1.15],  # 3 R elbow
    [0.24, 0.08, 0.90],  # 4 R wrist
    [-0.18, 0.00, 1.43],   # 5 L shoulder
    [-0.22, 0.02, 1.15],   # 6 L elbow
    [-0.24, 0.08, 0.90],   # 7 L wrist
    [0.00, 0.00, 0.95],   # 8 mid hip
    [0.10, 0.00, 0.93],  # 9 R hip
    [0.11, 0.02, 0.50],  # 10 R knee
    [0.12, 0.00, 0.08],  # 11 R ankle
    [-0.10, 0.00, 0.93],   # 12 L hip
    [-0.11, 0.02, 0.50],   # 13 L knee
    [-0.12, 0.00, 0.08],   # 14 L ankle
    [0.03, 0.07, 1.66],  # 15 R eye
    [-0.03, 0.07, 1.66],   # 16 L eye
    [0.08, 0.00, 1.63],  # 17 R ear
    [-0.08, 0.00, 1.63],   # 18 L ear
    [-0.13, 0.14, 0.02],   # 19 L big toe
    [-0.16, 0.12, 0.02],   # 20 L small toe
    [-0.12, -0.05, 0.03],  # 21 L heel
    [0.13, 0.14, 0.02],  # 22 R big toe
    [0.16, 0.12, 0.02],  # 23 R small toe
    [0.12, -0.05, 0.03], # 24 R heel
])


def body25(center=(0.0, 0.0), yaw: float = 0.0) -> np.ndarray:
    """(25, 3) joints of a standing person at floor position `center`, turned by `yaw` about z."""
    c, s = np.cos(yaw), np.sin(yaw)
    Rz = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    return _BODY25 @ Rz.T + np.array([center[0], center[1], 0.0])


def look_at_camera(name: str, position, target=(0.0, 0.0, 1.0), f: float = 800.0,
                   size=(1000, 800)) -> Camera:
    C = np.asarray(position, dtype=np.float64)
    fwd = np.asarray(target, dtype=np.float64) - C
    fwd /= np.linalg.norm(fwd)
    right = np.cross(fwd, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    down = np.cross(fwd, right)
    R = np.stack([right, down, fwd])
    K = np.array([[f, 0, size[0] / 2], [0, f, size[1] / 2], [0, 0, 1.0]])
    return Camera(name=name, K=K, dist=np.zeros(5), R=R, t=-R @ C, width=size[0], height=size[1])


def ring(n: int = 4, radius: float = 5.0, height: float = 2.0) -> list[Camera]:
    """n cameras on a circle around the origin, looking at (0, 0, 1)."""
    return [look_at_camera(f"cam{k}", (radius * np.cos(2 * np.pi * k / n), radius * np.sin(2 * np.pi * k / n),
                                       height)) for k in range(n)]


def observe(camera: Camera, joints: np.ndarray, score: float = 0.9) -> np.ndarray:
    """(J, 3) rows (u, v, score) of joints seen by camera; joints outside the image get score 0."""
    uv = camera.project(joints)
    ok = camera.visible(joints)
    return np.concatenate([np.where(ok[:, None], uv, np.nan), np.where(ok, score, 0.0)[:, None]], axis=1)


def smpl_people(model, P=2, F=8, seed=0):
    """P people over F frames, smooth motion, standing upright in the Z-up world; (params, body25 joints)."""
    g = torch.Generator().manual_seed(seed)
    t = torch.linspace(0, 1, F)
    betas = torch.randn(P, 10, generator=g) * 0.8
    go = (torch.tensor([[np.pi / 2, 0, 0]]) + 0.2 * torch.randn(P, 1, 3, generator=g)
          + 0.3 * t[None, :, None] * torch.tensor([0, 0, 1.0])).reshape(P * F, 3)
    bp = 0.3 * torch.randn(P, 1, 69, generator=g) * torch.ones(P, F, 1) + 0.05 * t[None, :, None]
    for j in (3, 6, 9, 10, 11, 22, 23):             # spine, feet, hands unrotated
        bp[..., 3 * (j - 1):3 * j] = 0.0
    tr = (torch.tensor([[-0.6, 0.0, 1.0], [0.6, 0.0, 1.0]])[:P, None] + 0.1 * t[None, :, None]).reshape(P * F, 3)
    with torch.no_grad():
        out = model(betas.repeat_interleave(F, 0), go, bp.reshape(P * F, 69), tr)
        kp = model.keypoints(out.vertices, out.joints, "body25").reshape(P, F, 25, 3).double().numpy()
    return betas.numpy(), kp
