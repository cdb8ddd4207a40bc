"""Operations over a triangle mesh's connectivity: averaging along edges and midpoint subdivision.

The clothing field is smoothed over the surface rather than in space, so two body parts that touch in
the rest pose (arm and torso) do not blend; subdivision refines the rendered surface so that it is not
tessellated like the body model the estimator fits.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import sparse


def mesh_edges(faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unique undirected edges of a mesh.

    Args:
        faces: (F, 3) vertex indices.
    Returns:
        edges (E, 2) with edges[:, 0] < edges[:, 1]; face_edges (F, 3) the edge index of each face's
        sides (v0 v1), (v1 v2), (v2 v0).
    """
    sides = np.stack([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]], axis=1).reshape(-1, 2)
    edges, inverse = np.unique(np.sort(sides, axis=1), axis=0, return_inverse=True)
    return edges, inverse.reshape(-1, 3)


def smooth_on_mesh(values: np.ndarray, faces: np.ndarray, iterations: int, step: float = 0.5) -> np.ndarray:
    """Diffuse per-vertex values along the mesh edges: each iteration moves every value `step` of the way
    to the mean of its neighbours. A convex combination, so bounds (non-negativity) are kept.

    Args:
        values: (V,) or (V, C). faces: (F, 3). iterations: how many averaging steps. step: in (0, 1].
    Returns:
        The smoothed values, same shape (float64).
    """
    n = len(values)
    edges, _ = mesh_edges(faces)
    ones = np.ones(2 * len(edges))
    adjacency = sparse.csr_matrix((ones, (np.r_[edges[:, 0], edges[:, 1]], np.r_[edges[:, 1], edges[:, 0]])),
                                  shape=(n, n))
    degree = np.asarray(adjacency.sum(axis=1)).ravel()
    mean = sparse.diags(1.0 / np.maximum(degree, 1.0)) @ adjacency
    out = np.asarray(values, dtype=np.float64)
    isolated = degree == 0
    for _ in range(iterations):
        moved = (1.0 - step) * out + step * (mean @ out)
        out = np.where(isolated.reshape((-1,) + (1,) * (out.ndim - 1)), out, moved)
    return out


@dataclass(frozen=True)
class Subdivision:
    """One step of midpoint subdivision: every triangle split into four at its edge midpoints.

    Attributes:
        faces: (4F, 3) the finer faces (winding kept); vertex ids < V are the original vertices, V + e
            the midpoint of edge e.
        edges: (E, 2) the split edges.
        parent: (4F,) the original face of each finer face.
    """

    faces: np.ndarray
    edges: np.ndarray
    parent: np.ndarray

    def vertex_values(self, values: np.ndarray) -> np.ndarray:
        """Per-vertex values (V, ...) of the coarse mesh -> (V + E, ...) of the fine one (midpoints
        take the mean of their edge's ends: the fine surface lies on the coarse one)."""
        return np.concatenate([values, 0.5 * (values[self.edges[:, 0]] + values[self.edges[:, 1]])])


def midpoint_subdivision(faces: np.ndarray, vertex_count: int) -> Subdivision:
    """The midpoint subdivision of a mesh of `vertex_count` vertices and faces (F, 3)."""
    edges, face_edges = mesh_edges(faces)
    a, b, c = faces[:, 0], faces[:, 1], faces[:, 2]
    ab, bc, ca = (vertex_count + face_edges[:, k] for k in range(3))
    fine = np.stack([np.stack([a, ab, ca], 1), np.stack([ab, b, bc], 1), np.stack([ca, bc, c], 1),
                     np.stack([ab, bc, ca], 1)], axis=1).reshape(-1, 3)
    return Subdivision(fine.astype(faces.dtype), edges, np.repeat(np.arange(len(faces)), 4))
