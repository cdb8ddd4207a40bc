"""Start a canonical field with the body's shape and the observed colours: densities fitted to
inside/outside the canonical mesh, colours to the mean colour each vertex shows in the training views.

A fresh field is a uniform fog, so every sample near the body is evaluated (nothing is opaque, nothing
can be culled) and colours learn slowly through it. A few hundred cheap density-only steps against the
canonical body mesh give an opaque body from the first training step, so the two-pass renderer culls the
samples behind the surface. Inside/outside uses the normal of the nearest vertex (exact enough within the
deformer's 5 cm shell, where the field is ever queried). The vertex colours give a coarse texture
(vertex spacing ~2 cm) that photometric training then refines, instead of learning it from grey.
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


def inside_labels(points: np.ndarray, vertices: np.ndarray, normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(N,) bool: points (N, 3) behind the tangent plane of their nearest vertex (inside the body), and
    that nearest vertex (N,)."""
    _, idx = cKDTree(vertices).query(points)
    return np.einsum("ij,ij->i", points - vertices[idx], normals[idx]) < 0, idx


def fit_field_to_body(field: torch.nn.Module, vertices: torch.Tensor, faces: torch.Tensor, steps: int,
                      colours: np.ndarray | None = None, seen: np.ndarray | None = None, shell: float = 0.05,
                      batch: int = 2048, lr: float = 1e-2, density_weight: float = 10.0, seed: int = 0) -> float:
    """Fit the field to the canonical body: 1 cm of the inside opaque and 10 cm of the outside clear at points
    up to `shell` metres inside and 1.2 `shell` outside the surface, and (if given) the colour of the
    nearest vertex.

    Args:
        field: a field with `density(x)` and `forward(x) -> (sigma, rgb)` (trained in place).
        vertices: (V, 3) canonical mesh; faces: (F, 3).
        steps: Adam steps; density_weight: weight of the inside/outside term against the colour term
            (they share the hash grid, and the shape matters more).
        colours: (V, 3) vertex colours in [0, 1] (e.g. `views.mean_vertex_colours`); seen: (V,) bool,
            vertices without an observed colour get no colour loss.
    Returns:
        the fraction of correctly classified (inside/outside) points of the last batch.
    """
    v = vertices.detach().cpu().double().numpy()
    normals = vertex_normals(v, faces.cpu().numpy().astype(np.int64))
    rng = np.random.default_rng(seed)
    count = batch * steps  # every step sees fresh points (a small reused pool is fitted, not the body)
    # Points along the vertex normals over the whole shell the deformer accepts (untrained regions would
    # keep the initial fog), jittered tangentially.
    pick = rng.integers(len(v), size=count)
    offset = rng.uniform(-shell, 1.2 * shell, size=(count, 1))
    points = v[pick] + offset * normals[pick] + rng.normal(scale=0.01, size=(count, 3))
    labels, nearest = inside_labels(points, v, normals)
    device = next(field.parameters()).device
    x = torch.as_tensor(points, dtype=torch.float32, device=device)
    y = torch.as_tensor(labels, dtype=torch.float32, device=device)
    if colours is not None:
        c = torch.as_tensor(colours[nearest], dtype=torch.float32, device=device)
        w = torch.as_tensor((seen[nearest] if seen is not None else np.ones(count, bool)), dtype=torch.float32,
                            device=device)
    params = [p for p in field.parameters() if p.requires_grad]
    opt = torch.optim.Adam(params, lr=lr, betas=(0.9, 0.99), eps=1e-15, fused=True)
    accuracy = 0.0
    for k in range(steps):
        pick = torch.arange(k * batch, (k + 1) * batch, device=device)
        if colours is None:
            sigma, rgb = field.density(x[pick]), None
        else:
            sigma, rgb = field(x[pick])
        # Inside: 1 cm opaque. Outside: 10 cm transparent, so that no faint tail survives that a grazing
        # ray would accumulate into a fattened silhouette.
        alpha = 1.0 - torch.exp(-torch.relu(sigma) * 0.01)
        alpha_long = 1.0 - torch.exp(-torch.relu(sigma) * 0.1)
        target = y[pick]
        loss = density_weight * (target * (1.0 - alpha) ** 2 + (1.0 - target) * alpha_long ** 2).mean()
        if rgb is not None:
            loss = loss + (w[pick, None] * (rgb - c[pick]) ** 2).sum() / w[pick].sum().clamp_min(1.0)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        accuracy = float(((alpha > 0.5) == (target > 0.5)).float().mean())
    logger.debug("field init: %d steps, inside/outside accuracy %.3f", steps, accuracy)
    return accuracy
