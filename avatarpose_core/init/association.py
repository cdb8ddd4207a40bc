"""Cross-view association of per-view 2D people into 3D people, one frame at a time.

Track first, then new people: each tracked person's predicted 3D skeleton is projected into every view and
claims the detection it explains best (Hungarian per view, error in metres at the joint's depth). The
detections left over are paired across views by how close their joints' back-projected rays pass (metres),
and pairs are merged greedily into clusters holding at most one person per view, only while every pair of
members stays consistent. Errors are truncated per joint, so a few wrong joints of people in contact (their
2D skeletons overlapping) cannot veto a match, and are averaged over the joints both sides see.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from scipy.optimize import linear_sum_assignment

from avatarpose_core.cameras.camera import Camera
from avatarpose_core.init.triangulation import metric_reprojection_error, ray_distances, triangulate_dlt


@dataclass(frozen=True)
class AssociationConfig:
    """Thresholds in metres; `min_common_joints` joints must be seen by both sides of a comparison."""
    anchor_threshold: float = 0.12      # mean joint error for a track to claim a detection
    pair_threshold: float = 0.10        # mean ray distance for two detections to be one person
    joint_error_cap: float = 0.40       # per-joint errors are truncated here
    min_common_joints: int = 5
    min_score: float = 0.1              # detections below this confidence do not count


@dataclass
class ViewGeometry:
    """The fixed geometry of the V cameras of a capture (undistorted pinhole), in one stacked form."""
    names: list[str]
    P: np.ndarray            # (V, 3, 4)
    focal: np.ndarray        # (V,)
    centers: np.ndarray      # (V, 3)
    K_inv: np.ndarray        # (V, 3, 3)
    R: np.ndarray            # (V, 3, 3)

    @classmethod
    def from_cameras(cls, cameras: list[Camera]) -> ViewGeometry:
        return cls(names=[c.name for c in cameras],
                   P=np.stack([c.projection_matrix for c in cameras]),
                   focal=np.array([0.5 * (c.K[0, 0] + c.K[1, 1]) for c in cameras]),
                   centers=np.stack([c.center for c in cameras]),
                   K_inv=np.stack([np.linalg.inv(c.K) for c in cameras]),
                   R=np.stack([c.R for c in cameras]))

    def ray_directions(self, v: int, uv: np.ndarray) -> np.ndarray:
        """Unit world directions (..., 3) of undistorted pixels uv (..., 2) of view v."""
        d = np.concatenate([uv, np.ones_like(uv[..., :1])], -1) @ self.K_inv[v].T @ self.R[v]
        return d / np.linalg.norm(d, axis=-1, keepdims=True)

    @cached_property
    def pixel_to_ray(self) -> np.ndarray:
        """(V, 3, 3) R^T K^-1 of each view, computed once: (u, v, 1) -> world ray direction."""
        return np.swapaxes(self.R, 1, 2) @ self.K_inv

    def rays(self, uv: np.ndarray) -> np.ndarray:
        """Unit world directions (..., V, 3) of undistorted pixels uv (..., V, 2) of every view; NaN where uv is."""
        d = (self.pixel_to_ray @ np.concatenate([uv, np.ones_like(uv[..., :1])], -1)[..., None])[..., 0]
        return d / np.sqrt((d * d).sum(-1, keepdims=True))


@dataclass
class Cluster:
    """One 3D person hypothesis: `members[v] = p` (person p of view v); `track` index or -1 if new."""
    members: dict[int, int] = field(default_factory=dict)
    track: int = -1


def _truncated_mean(err: np.ndarray, ok: np.ndarray, cap: float, min_count: int) -> np.ndarray:
    """Mean over the last axis of min(err, cap) where ok; inf where fewer than min_count are ok."""
    n = ok.sum(-1)
    total = np.where(ok, np.minimum(np.nan_to_num(err, nan=cap, posinf=cap), cap), 0.0).sum(-1)
    return np.where(n >= min_count, total / np.maximum(n, 1), np.inf)


def anchor_costs(geom: ViewGeometry, v: int, anchors: np.ndarray, people: np.ndarray,
                 config: AssociationConfig) -> np.ndarray:
    """(T, P) mean truncated error (metres) between T 3D skeletons (T, J, 3) and view v's people (P, J, 3)."""
    if len(anchors) == 0 or len(people) == 0:
        return np.zeros((len(anchors), len(people)))
    err, depth = metric_reprojection_error(geom.P[v:v + 1], geom.focal[v:v + 1], anchors[:, None],
                                           people[None, :, :, None, :2])     # (T, P, J, 1)
    err, depth = err[..., 0], depth[..., 0]
    ok = (people[None, :, :, 2] >= config.min_score) & np.isfinite(anchors).all(-1)[:, None] & (depth > 0)
    return _truncated_mean(err, ok, config.joint_error_cap, config.min_common_joints)


def pair_costs(geom: ViewGeometry, a: int, b: int, people_a: np.ndarray, people_b: np.ndarray,
               config: AssociationConfig) -> np.ndarray:
    """(Pa, Pb) mean truncated ray distance (metres) between the people of views a and b."""
    if len(people_a) == 0 or len(people_b) == 0:
        return np.zeros((len(people_a), len(people_b)))
    da = geom.ray_directions(a, np.nan_to_num(people_a[..., :2]))[:, None]   # (Pa, 1, J, 3)
    db = geom.ray_directions(b, np.nan_to_num(people_b[..., :2]))[None]      # (1, Pb, J, 3)
    dist = ray_distances(geom.centers[a], da, geom.centers[b], db)            # (Pa, Pb, J)
    ok = ((people_a[:, None, :, 2] >= config.min_score) & (people_b[None, :, :, 2] >= config.min_score))
    return _truncated_mean(dist, ok, config.joint_error_cap, config.min_common_joints)


def claim_by_anchors(geom: ViewGeometry, views: list[np.ndarray], anchors: np.ndarray,
                     taken: list[np.ndarray], clusters: list[Cluster], config: AssociationConfig,
                     track_of_anchor: np.ndarray) -> None:
    """Let each anchor (T, J, 3) claim at most one free detection per view (Hungarian), in place.

    `taken[v]` marks view v's detections already used; `clusters[t]` receives anchor t's claims for views
    it does not hold yet; `track_of_anchor` (T,) gives the cluster index of each anchor.
    """
    for v, people in enumerate(views):
        free = np.nonzero(~taken[v])[0]
        wanting = np.array([t for t in range(len(anchors)) if v not in clusters[track_of_anchor[t]].members],
                           dtype=np.int64)
        if len(free) == 0 or len(wanting) == 0:
            continue
        cost = anchor_costs(geom, v, anchors[wanting], people[free], config)
        rows, cols = linear_sum_assignment(np.where(np.isfinite(cost), cost, 1e6))
        for r, c in zip(rows, cols):
            if cost[r, c] < config.anchor_threshold:
                clusters[track_of_anchor[wanting[r]]].members[v] = int(free[c])
                taken[v][free[c]] = True


def cluster_free_people(geom: ViewGeometry, views: list[np.ndarray], taken: list[np.ndarray],
                        config: AssociationConfig) -> list[Cluster]:
    """Greedy clustering of the untaken detections of all views by pairwise ray consistency."""
    nodes = [(v, p) for v, people in enumerate(views) for p in range(len(people)) if not taken[v][p]]
    index = {node: k for k, node in enumerate(nodes)}
    n = len(nodes)
    cost = np.full((n, n), np.inf)
    V = len(views)
    for a in range(V):
        for b in range(a + 1, V):
            fa = [p for p in range(len(views[a])) if not taken[a][p]]
            fb = [p for p in range(len(views[b])) if not taken[b][p]]
            if not fa or not fb:
                continue
            c = pair_costs(geom, a, b, views[a][fa], views[b][fb], config)
            ia = np.array([index[(a, p)] for p in fa])
            ib = np.array([index[(b, p)] for p in fb])
            cost[np.ix_(ia, ib)] = c
            cost[np.ix_(ib, ia)] = c.T
    group = np.arange(n)               # cluster label of each node
    members: dict[int, set[int]] = {k: {k} for k in range(n)}
    iu, ju = np.nonzero(np.triu(cost < config.pair_threshold, 1))
    # Two views alone cannot tell a person from a "ghost" (rays of two different people can meet, e.g.
    # along the baseline of opposite cameras): pairs confirmed by more other views go first.
    confirm = _confirmations(geom, views, taken, [nodes[i] for i in iu], [nodes[j] for j in ju], config)
    for k in np.lexsort((cost[iu, ju], -confirm)):
        ga, gb = group[iu[k]], group[ju[k]]
        if ga == gb:
            continue
        A, B = members[ga], members[gb]
        if {nodes[x][0] for x in A} & {nodes[x][0] for x in B}:
            continue                   # one person per view
        block = cost[np.ix_(sorted(A), sorted(B))]
        if not np.all(block < 1.5 * config.pair_threshold) or block.mean() >= config.pair_threshold:
            continue
        members[ga] = A | B
        for x in B:
            group[x] = ga
        del members[gb]
    out = []
    for g, m in members.items():
        if len(m) >= 2:
            out.append(Cluster(members={nodes[x][0]: nodes[x][1] for x in m}))
            for x in m:
                taken[nodes[x][0]][nodes[x][1]] = True
    return out


def _confirmations(geom: ViewGeometry, views: list[np.ndarray], taken: list[np.ndarray],
                   first: list[tuple[int, int]], second: list[tuple[int, int]],
                   config: AssociationConfig) -> np.ndarray:
    """(K,) number of other views holding a free detection that the 3D skeleton of each pair explains."""
    K = len(first)
    if K == 0:
        return np.zeros(0, dtype=np.int64)
    P_pairs = np.stack([geom.P[[a, b]] for (a, _), (b, _) in zip(first, second)])       # (K, 2, 3, 4)
    obs = np.stack([np.stack([views[a][p], views[b][q]]) for (a, p), (b, q) in zip(first, second)])
    w = np.where(obs[..., 2] >= config.min_score, np.minimum(obs[..., 2], 1.0), 0.0)      # (K, 2, J)
    X = triangulate_dlt(P_pairs[:, None], np.swapaxes(obs[..., :2], 1, 2), np.swapaxes(w, 1, 2))  # (K, J, 3)
    count = np.zeros(K, dtype=np.int64)
    for v, people in enumerate(views):
        free = np.nonzero(~taken[v])[0]
        if len(free) == 0:
            continue
        cost = anchor_costs(geom, v, X, people[free], config)                           # (K, F)
        explained = (cost < config.anchor_threshold).any(1)
        involved = np.array([a == v or b == v for (a, _), (b, _) in zip(first, second)])
        count += explained & ~involved
    return count
