"""How deep two posed bodies interpenetrate: depth of each mesh's vertices inside the other.

Depth is the distance to the other mesh's surface, signed by the angle-weighted pseudo-normal of the
nearest feature (fast: only faces near each point are visited). `winding_numbers` is the slow exact
reference for inside-ness (robust even where posed LBS meshes self-intersect), used to check it.
Pure torch, device-agnostic; used to check that ground-truth contact stays within a tolerance.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from torch import Tensor


def winding_numbers(points: Tensor, vertices: Tensor, faces: Tensor, chunk: int = 256) -> Tensor:
    """Generalised winding number of each point w.r.t. a closed triangle mesh (1 inside, 0 outside).

    Args:
        points: (N, 3); vertices: (V, 3); faces: (F, 3) long, outward-oriented.
    Returns:
        (N,) winding numbers (Van Oosterom-Strackee solid angles summed over faces, divided by 4 pi).
    """
    tri = vertices[faces]  # (F, 3, 3)
    out = []
    for start in range(0, points.shape[0], chunk):
        rel = tri.unsqueeze(0) - points[start:start + chunk, None, None, :]  # (n, F, 3, 3)
        a, b, c = rel.unbind(2)
        la, lb, lc = a.norm(dim=-1), b.norm(dim=-1), c.norm(dim=-1)
        det = (a * torch.cross(b, c, dim=-1)).sum(-1)
        denom = la * lb * lc + (a * b).sum(-1) * lc + (b * c).sum(-1) * la + (c * a).sum(-1) * lb
        out.append(torch.atan2(det, denom).sum(-1) / (2.0 * math.pi))
    return torch.cat(out) if out else points.new_zeros(0)


def _closest_points_on_triangles(p: Tensor, a: Tensor, b: Tensor, c: Tensor) -> tuple[Tensor, Tensor]:
    """Closest point on each triangle and the feature it lies on (Ericson, Real-Time Collision Detection).

    Args: p, a, b, c: (..., 3) broadcastable. Returns q (..., 3) and region (...,) long:
    0, 1, 2 = vertex a, b, c; 3, 4, 5 = edge ab, bc, ca; 6 = face interior.
    """
    ab, ac, ap, bp, cp = b - a, c - a, p - a, p - b, p - c
    d1, d2 = (ab * ap).sum(-1), (ac * ap).sum(-1)
    d3, d4 = (ab * bp).sum(-1), (ac * bp).sum(-1)
    d5, d6 = (ab * cp).sum(-1), (ac * cp).sum(-1)
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2
    eps = 1e-20
    denom = (va + vb + vc).clamp_min(eps)
    v_in, w_in = vb / denom, vc / denom
    q = a + ab * v_in.unsqueeze(-1) + ac * w_in.unsqueeze(-1)
    region = torch.full_like(d1, 6, dtype=torch.long)
    # lowest priority first, so that earlier Voronoi tests win (as in Ericson's early returns)
    cases = [
        ((va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0), 4,
         lambda: b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)).clamp_min(eps)).unsqueeze(-1)),
        ((vb <= 0) & (d2 >= 0) & (d6 <= 0), 5, lambda: a + ac * (d2 / (d2 - d6).clamp_min(eps)).unsqueeze(-1)),
        ((d6 >= 0) & (d5 <= d6), 2, lambda: c.expand_as(q)),
        ((vc <= 0) & (d1 >= 0) & (d3 <= 0), 3, lambda: a + ab * (d1 / (d1 - d3).clamp_min(eps)).unsqueeze(-1)),
        ((d3 >= 0) & (d4 <= d3), 1, lambda: b.expand_as(q)),
        ((d1 <= 0) & (d2 <= 0), 0, lambda: a.expand_as(q)),
    ]
    for mask, code, point in cases:
        q = torch.where(mask.unsqueeze(-1), point(), q)
        region = torch.where(mask, code, region)
    return q, region


@dataclass(frozen=True)
class MeshQuery:
    """A closed mesh prepared for signed-distance queries (angle-weighted pseudo-normals, adjacency)."""

    vertices: Tensor  # (V, 3)
    faces: Tensor  # (F, 3)
    feature_normals: Tensor  # (F, 7, 3): pseudo-normal of each face's vertices a,b,c, edges ab,bc,ca, interior
    vertex_faces: Tensor  # (V, K) faces around each vertex (padded by repetition)

    @staticmethod
    def build(vertices: Tensor, faces: Tensor) -> "MeshQuery":
        tri = vertices[faces]
        cross = torch.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0], dim=-1)
        face_n = cross / cross.norm(dim=-1, keepdim=True).clamp_min(1e-20)
        corner_angles = []
        for i in range(3):
            e1, e2 = tri[:, (i + 1) % 3] - tri[:, i], tri[:, (i + 2) % 3] - tri[:, i]
            cos = (e1 * e2).sum(-1) / (e1.norm(dim=-1) * e2.norm(dim=-1)).clamp_min(1e-20)
            corner_angles.append(torch.acos(cos.clamp(-1.0, 1.0)))
        vertex_n = torch.zeros_like(vertices)
        for i in range(3):
            vertex_n.index_add_(0, faces[:, i], corner_angles[i].unsqueeze(-1) * face_n)
        # the face across each edge: match each directed edge (i, j) with its twin (j, i)
        num_v, dev = vertices.shape[0], faces.device
        edges = torch.stack([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]], 1).reshape(-1, 2)
        keys, twins = edges[:, 0] * num_v + edges[:, 1], edges[:, 1] * num_v + edges[:, 0]
        order = torch.argsort(keys)
        pos = torch.searchsorted(keys[order], twins).clamp_max(len(keys) - 1)
        own_face = torch.arange(len(keys), device=dev) // 3
        twin_face = torch.where(keys[order][pos] == twins, order[pos] // 3, own_face)
        edge_n = face_n.repeat_interleave(3, 0) + face_n[twin_face]
        normals = torch.cat([vertex_n[faces], edge_n.reshape(-1, 3, 3), face_n.unsqueeze(1)], 1)
        counts = torch.bincount(faces.reshape(-1), minlength=num_v)
        slot = torch.zeros(faces.numel(), dtype=torch.long, device=dev)
        flat = faces.reshape(-1)
        order_v = torch.argsort(flat, stable=True)
        starts = torch.cumsum(counts, 0) - counts
        slot[order_v] = torch.arange(flat.numel(), device=dev) - starts[flat[order_v]]
        vertex_faces = torch.full((num_v, int(counts.max())), -1, dtype=torch.long, device=dev)
        vertex_faces[flat, slot] = torch.arange(flat.numel(), device=dev) // 3
        vertex_faces = torch.where(vertex_faces < 0, vertex_faces[:, :1], vertex_faces)
        return MeshQuery(vertices, faces, normals, vertex_faces)


def signed_distances(points: Tensor, mesh: MeshQuery, k: int = 8, chunk: int = 2048) -> Tensor:
    """Signed distance (N,) of points (N, 3) to a closed mesh: negative inside.

    The nearest triangle is searched among the faces around the k nearest mesh vertices; the sign comes
    from the angle-weighted pseudo-normal of the closest feature (exact for a closed, non
    self-intersecting mesh). Differentiable w.r.t. points and mesh vertices.
    """
    out = []
    tri = mesh.vertices[mesh.faces]
    for start in range(0, points.shape[0], chunk):
        p = points[start:start + chunk]
        near = torch.cdist(p, mesh.vertices).topk(min(k, mesh.vertices.shape[0]), largest=False).indices
        cand = mesh.vertex_faces[near].reshape(p.shape[0], -1)  # (n, C)
        corners = tri[cand]  # (n, C, 3, 3)
        q, region = _closest_points_on_triangles(p.unsqueeze(1), *corners.unbind(2))
        dist = (p.unsqueeze(1) - q).norm(dim=-1)
        best = dist.argmin(1, keepdim=True)
        face = cand.gather(1, best).squeeze(1)
        feature = region.gather(1, best).squeeze(1)
        normal = mesh.feature_normals[face, feature]
        q_best = q.gather(1, best.unsqueeze(-1).expand(-1, -1, 3)).squeeze(1)
        sign = torch.where(((p - q_best) * normal).sum(-1) < 0, -1.0, 1.0)
        out.append(sign * dist.gather(1, best).squeeze(1))
    return torch.cat(out) if out else points.new_zeros(0)


def penetration_depths(points: Tensor, vertices: Tensor, faces: Tensor) -> Tensor:
    """Depth (N,) of each point inside the closed mesh (distance to its surface), 0 for points outside."""
    depths = points.new_zeros(points.shape[0])
    lo, hi = vertices.amin(0), vertices.amax(0)
    candidates = torch.nonzero(((points >= lo) & (points <= hi)).all(-1)).squeeze(-1)  # outside the box: out
    if candidates.numel():
        sd = signed_distances(points[candidates], MeshQuery.build(vertices, faces))
        depths[candidates] = (-sd).clamp_min(0.0)
    return depths


@dataclass(frozen=True)
class Interpenetration:
    """Vertices of each mesh inside the other: depths in metres (0 and 0 when nothing penetrates)."""

    max_depth: float
    mean_depth: float  # over penetrating vertices only
    num_penetrating: int
    a_in_b_max: float
    b_in_a_max: float


@torch.no_grad()
def measure_interpenetration(vertices_a: Tensor, faces_a: Tensor, vertices_b: Tensor,
                             faces_b: Tensor | None = None) -> Interpenetration:
    """Interpenetration of two posed closed meshes (V_a, 3) and (V_b, 3); faces_b defaults to faces_a."""
    faces_b = faces_a if faces_b is None else faces_b
    a_in_b = penetration_depths(vertices_a, vertices_b, faces_b)
    b_in_a = penetration_depths(vertices_b, vertices_a, faces_a)
    depths = torch.cat([a_in_b, b_in_a])
    positive = depths[depths > 0]
    return Interpenetration(
        max_depth=float(depths.max()) if depths.numel() else 0.0,
        mean_depth=float(positive.mean()) if positive.numel() else 0.0,
        num_penetrating=int(positive.numel()),
        a_in_b_max=float(a_in_b.max()) if a_in_b.numel() else 0.0,
        b_in_a_max=float(b_in_a.max()) if b_in_a.numel() else 0.0,
    )
