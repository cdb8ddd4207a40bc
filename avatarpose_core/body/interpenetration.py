"""How deep posed body meshes are inside one another: depth of each mesh's points inside the other.

Depth of a point inside a closed mesh = its distance to the surface where it is inside, else 0.
Inside/outside comes from the closest surface point and the angle-weighted pseudo-normal of the
feature it lies on (face, edge or vertex; Baerentzen & Aanaes 2005), which is exact for a closed
manifold mesh; the closest point is searched among the faces around the point's nearest vertices.
By default only points inside the mesh's bounding box whose nearest vertex normal faces away are
tested: this misses depths below about one edge length (~1 cm), never deeper ones, and keeps the exact
test to the few points near a contact, which the synthetic generator's placement and separation loops
(dozens of queries per motion) need. `measure_interpenetration`, a metric, tests every point in the box.
`winding_numbers` is the slow O(points x faces) exact reference the tests compare with.
Pure numpy float64 (torch tensors accepted where said). How much volume bodies share: `shared_volume`.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from scipy.spatial import cKDTree

if TYPE_CHECKING:
    import torch


def as_array(x: np.ndarray | torch.Tensor, dtype: type = np.float64) -> np.ndarray:
    """numpy array of `x`, a numpy array, sequence or torch tensor (detached, moved to the CPU)."""
    if hasattr(x, "detach"):
        x = x.detach().cpu().numpy()
    return np.asarray(x, dtype=dtype)


def pseudo_normals(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unit face normals (F, 3), angle-weighted vertex normals (V, 3) and edge normals (F, 3, 3).

    Edge k of face f runs from corner k to corner k+1; its normal is the mean of the two faces'.
    """
    tri = vertices[faces]
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    face_n = cross / np.maximum(np.linalg.norm(cross, axis=-1, keepdims=True), 1e-20)
    vert_n = np.zeros_like(vertices)
    for k in range(3):
        u = tri[:, (k + 1) % 3] - tri[:, k]
        w = tri[:, (k + 2) % 3] - tri[:, k]
        cos = np.sum(u * w, -1) / np.maximum(np.linalg.norm(u, axis=-1) * np.linalg.norm(w, axis=-1), 1e-20)
        weighted = face_n * np.arccos(np.clip(cos, -1, 1))[:, None]
        for axis in range(3):  # bincount: a scatter-add much faster than np.add.at
            vert_n[:, axis] += np.bincount(faces[:, k], weighted[:, axis], minlength=len(vertices))
    vert_n /= np.maximum(np.linalg.norm(vert_n, axis=-1, keepdims=True), 1e-20)
    # pair each directed edge (i, j) with its twin (j, i) of the neighbouring face
    F = len(faces)
    i, j = faces, np.roll(faces, -1, axis=1)
    key = (np.minimum(i, j).astype(np.int64) * len(vertices) + np.maximum(i, j)).ravel()
    order = np.argsort(key, kind="stable")
    twin = np.arange(3 * F)
    same = key[order[:-1]] == key[order[1:]]
    twin[order[:-1][same]], twin[order[1:][same]] = order[1:][same], order[:-1][same]
    edge_n = face_n[:, None] + face_n[twin // 3].reshape(F, 3, 3)
    edge_n /= np.maximum(np.linalg.norm(edge_n, axis=-1, keepdims=True), 1e-20)
    return face_n, vert_n, edge_n


def winding_numbers(points: np.ndarray, vertices: np.ndarray, faces: np.ndarray,
                    chunk: int = 32) -> np.ndarray:
    """Generalised winding numbers (N,) of points (N, 3) w.r.t. a mesh: ~1 inside, ~0 outside (slow).

    Van Oosterom-Strackee solid angles summed over faces over 4 pi: exact inside-ness even where a
    posed LBS mesh intersects itself, so it is the reference the fast tests are checked against.
    """
    out = np.zeros(len(points))
    tri = vertices[faces]
    for s in range(0, len(points), chunk):
        d = tri[None] - points[s:s + chunk, None, None]  # (n, F, 3, 3)
        a, b, c = d[..., 0, :], d[..., 1, :], d[..., 2, :]
        la, lb, lc = (np.linalg.norm(x, axis=-1) for x in (a, b, c))
        det = np.einsum("nfi,nfi->nf", a, np.cross(b, c))
        den = (la * lb * lc + np.einsum("nfi,nfi->nf", a, b) * lc + np.einsum("nfi,nfi->nf", b, c) * la
               + np.einsum("nfi,nfi->nf", c, a) * lb)
        out[s:s + chunk] = np.arctan2(det, den).sum(-1) / (2.0 * np.pi)
    return out


def closest_point_on_triangle(p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray
                               ) -> tuple[np.ndarray, np.ndarray]:
    """Closest points (..., 3) on triangles (a, b, c) to points p (all (..., 3)), and the feature
    (...,) they lie on: 0 inside the face, 1/2/3 corner a/b/c, 4/5/6 edge ab/bc/ca (Ericson 5.1.5)."""
    ab, ac, ap, bp, cp = b - a, c - a, p - a, p - b, p - c
    d1, d2 = np.sum(ab * ap, -1), np.sum(ac * ap, -1)
    d3, d4 = np.sum(ab * bp, -1), np.sum(ac * bp, -1)
    d5, d6 = np.sum(ab * cp, -1), np.sum(ac * cp, -1)
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2
    total = va + vb + vc
    total = np.where(np.abs(total) < 1e-30, 1e-30, total)
    closest = a + ab * (vb / total)[..., None] + ac * (vc / total)[..., None]
    feature = np.zeros(p.shape[:-1], dtype=np.int64)
    # later assignments win: edges, then corners (Ericson's order reversed)
    for mask, start, direction, t, code in (
        ((va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0), b, c - b, (d4 - d3) / np.maximum(d4 - d3 + d5 - d6, 1e-30), 5),
        ((vb <= 0) & (d2 >= 0) & (d6 <= 0), a, ac, d2 / np.maximum(d2 - d6, 1e-30), 6),
        ((vc <= 0) & (d1 >= 0) & (d3 <= 0), a, ab, d1 / np.maximum(d1 - d3, 1e-30), 4),
    ):
        closest = np.where(mask[..., None], start + direction * np.clip(t, 0, 1)[..., None], closest)
        feature = np.where(mask, code, feature)
    for mask, corner, code in (((d6 >= 0) & (d5 <= d6), c, 3), ((d3 >= 0) & (d4 <= d3), b, 2),
                               ((d1 <= 0) & (d2 <= 0), a, 1)):
        closest = np.where(mask[..., None], corner, closest)
        feature = np.where(mask, code, feature)
    return closest, feature


class MeshProbe:
    """One posed closed mesh, prepared for depth queries of many points."""

    def __init__(self, vertices: np.ndarray, faces: np.ndarray, neighbours: int = 4):
        self.vertices = as_array(vertices)
        self.faces = as_array(faces, np.int64)
        self.lo, self.hi = self.vertices.min(0), self.vertices.max(0)
        self.k = neighbours
        self._prepared = False

    def _prepare(self) -> None:
        """Normals, k-d tree and vertex -> faces table, built on the first query that needs them."""
        self.face_n, self.vert_n, self.edge_n = pseudo_normals(self.vertices, self.faces)
        self.tree = cKDTree(self.vertices)
        flat = self.faces.ravel()
        order = np.argsort(flat, kind="stable")
        verts = flat[order]
        counts = np.bincount(verts, minlength=len(self.vertices))
        starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
        self.vertex_faces = np.full((len(self.vertices), int(counts.max())), -1)
        self.vertex_faces[verts, np.arange(len(verts)) - starts[verts]] = order // 3
        self._prepared = True

    def depths(self, points: np.ndarray, shallow: bool = False) -> np.ndarray:
        """Penetration depth (N,) of each point (N, 3) inside the mesh, metres; 0 for points outside.

        shallow: also test points whose nearest vertex normal faces them (inside by less than about one
        edge length, if at all): exact shallow depths, at several times the cost near a contact.
        """
        out = np.zeros(len(points))
        idx = np.flatnonzero(np.all((points > self.lo) & (points < self.hi), axis=1))
        if not len(idx):
            return out
        if not self._prepared:
            self._prepare()
        _, near = self.tree.query(points[idx], k=self.k)
        if not shallow:  # keep the exact test below to the few points behind their nearest vertex
            behind = np.sum((points[idx] - self.vertices[near[:, 0]]) * self.vert_n[near[:, 0]], -1) < 0
            idx, near = idx[behind], near[behind]
            if not len(idx):
                return out
        faces = self.vertex_faces[near].reshape(len(idx), -1)  # (n, m), -1 padded
        valid = faces >= 0
        faces = np.maximum(faces, 0)
        tri = self.vertices[self.faces[faces]]  # (n, m, 3, 3)
        p = np.broadcast_to(points[idx, None], tri.shape[:2] + (3,))
        closest, feature = closest_point_on_triangle(p, tri[..., 0, :], tri[..., 1, :], tri[..., 2, :])
        dist = np.where(valid, np.linalg.norm(p - closest, axis=-1), np.inf)
        best = np.argmin(dist, axis=1)
        rows = np.arange(len(idx))
        face, feat = faces[rows, best], feature[rows, best]
        normal = self.face_n[face]
        corner = feat - 1
        is_corner = (feat >= 1) & (feat <= 3)
        normal[is_corner] = self.vert_n[self.faces[face[is_corner], corner[is_corner]]]
        is_edge = feat >= 4
        normal[is_edge] = self.edge_n[face[is_edge], feat[is_edge] - 4]
        inside = np.sum((points[idx] - closest[rows, best]) * normal, -1) < 0
        out[idx[inside]] = dist[rows, best][inside]
        return out


def pair_penetration(vertices_a: np.ndarray, vertices_b: np.ndarray, faces: np.ndarray) -> float:
    """Deepest point of either mesh inside the other (metres) for one frame."""
    return probe_penetration(MeshProbe(vertices_a, faces), MeshProbe(vertices_b, faces))


def probe_penetration(a: MeshProbe, b: MeshProbe, shift_b: np.ndarray | None = None) -> float:
    """Deepest point of either prepared mesh inside the other, with mesh b moved by `shift_b` (3,)."""
    shift = np.zeros(3) if shift_b is None else np.asarray(shift_b, dtype=np.float64)
    depth_ab = b.depths(a.vertices - shift).max(initial=0.0)
    depth_ba = a.depths(b.vertices + shift).max(initial=0.0)
    return float(max(depth_ab, depth_ba))


def penetration_per_frame(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Max interpenetration depth over all pairs of people, per frame: vertices (P, T, V, 3) -> (T,)."""
    P, T = vertices.shape[:2]
    out = np.zeros(T)
    for t in range(T):
        for a in range(P):
            for b in range(a + 1, P):
                out[t] = max(out[t], pair_penetration(vertices[a, t], vertices[b, t], faces))
    return out


@dataclass(frozen=True)
class Interpenetration:
    """Vertices of each mesh inside the other: depths in metres (0 and 0 when nothing penetrates)."""

    max_depth: float
    mean_depth: float  # over penetrating vertices only
    num_penetrating: int
    a_in_b_max: float
    b_in_a_max: float


def measure_interpenetration(vertices_a: np.ndarray | torch.Tensor, faces_a: np.ndarray | torch.Tensor,
                             vertices_b: np.ndarray | torch.Tensor,
                             faces_b: np.ndarray | torch.Tensor | None = None) -> Interpenetration:
    """Interpenetration of two posed closed meshes (V_a, 3) and (V_b, 3); faces_b defaults to faces_a.

    Every vertex is tested, shallow ones included, so counts and mean depths are exact; numpy arrays
    or torch tensors (any device; no gradient) are accepted.
    """
    faces_a = as_array(faces_a, np.int64)
    faces_b = faces_a if faces_b is None else as_array(faces_b, np.int64)
    va, vb = as_array(vertices_a), as_array(vertices_b)
    a_in_b = MeshProbe(vb, faces_b).depths(va, shallow=True)
    b_in_a = MeshProbe(va, faces_a).depths(vb, shallow=True)
    depths = np.concatenate([a_in_b, b_in_a])
    positive = depths[depths > 0]
    return Interpenetration(
        max_depth=float(depths.max(initial=0.0)),
        mean_depth=float(positive.mean()) if positive.size else 0.0,
        num_penetrating=int(positive.size),
        a_in_b_max=float(a_in_b.max(initial=0.0)),
        b_in_a_max=float(b_in_a.max(initial=0.0)),
    )
