"""Start a canonical field with the body's shape: densities fitted to inside/outside the canonical mesh.

A fresh field is a uniform fog, so every sample near the body is evaluated (nothing is opaque, nothing
can be culled) and colours learn slowly through it. A few hundred cheap density-only steps against the
canonical body mesh give an opaque body from the first training step, so the two-pass renderer culls the
samples behind the surface. Inside/outside uses the normal of the nearest vertex (exact enough within the
deformer's 5 cm shell, where the field is ever queried).
"""
from __future__ import annotations

import logging

import numpy as np
import torch
from scipy.spatial import cKDTree

logger = logging.getLogger(__name__)


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted unit vertex normals (V, 3) of a mesh (V, 3), (F, 3)."""
    tri = vertices[faces]
    fn = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    n = np.zeros_like(vertices)
    for k in range(3):
        np.add.at(n, faces[:, k], fn)
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)


def inside_labels(points: np.ndarray, vertices: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """(N,) bool: points (N, 3) behind the tangent plane of their nearest vertex (inside the body)."""
    _, idx = cKDTree(vertices).query(points)
    return np.einsum("ij,ij->i", points - vertices[idx], normals[idx]) < 0


def fit_density_to_mesh(field: torch.nn.Module, vertices: torch.Tensor, faces: torch.Tensor, steps: int,
                        shell: float = 0.05, batch: int = 8192,
                        lr: float = 1e-2, seed: int = 0) -> float:
    """Fit `field.density` so that 1 cm of the inside of the mesh is opaque and the outside empty, at
    points within about `shell` metres of the surface.

    Args:
        field: a field with `density(x (N, 3)) -> (N,)` and parameters (trained in place).
        vertices: (V, 3) canonical mesh; faces: (F, 3).
        steps: Adam steps (density MLP and encoding only see the gradient).
    Returns:
        the fraction of correctly classified points of the last batch.
    """
    v = vertices.detach().cpu().double().numpy()
    normals = vertex_normals(v, faces.cpu().numpy().astype(np.int64))
    rng = np.random.default_rng(seed)
    count = batch * 4
    points = v[rng.integers(len(v), size=count)] + rng.normal(scale=shell / 2, size=(count, 3))
    labels = inside_labels(points, v, normals)
    x = torch.as_tensor(points, dtype=torch.float32)
    y = torch.as_tensor(labels, dtype=torch.float32)
    params = [p for p in field.parameters() if p.requires_grad]
    opt = torch.optim.Adam(params, lr=lr, betas=(0.9, 0.99), eps=1e-15)
    gen = torch.Generator().manual_seed(seed)
    accuracy = 0.0
    for _ in range(steps):
        pick = torch.randint(count, (batch,), generator=gen)
        sigma = field.density(x[pick])
        alpha = 1.0 - torch.exp(-torch.relu(sigma) * 0.01)  # opacity of 1 cm: ~1 inside, ~0 outside
        target = y[pick]
        loss = ((alpha - target) ** 2).mean()
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        accuracy = float(((alpha > 0.5) == (target > 0.5)).float().mean())
    logger.debug("density init: %d steps, accuracy %.3f", steps, accuracy)
    return accuracy
