"""Volume shared by the posed meshes of different people, in cm^3: how much bodies overlap, as a metric.

Why counting crossings along columns: depths say how deep the deepest point is, not how much of two
bodies is in the same place. Each mesh is cut by vertical lines through the centres of an (x, y) grid
of `voxel` spacing over the overlap of two people's bounding boxes (only there can both be inside).
Every triangle whose (x, y) projection covers a column crosses it at one z, entering (+1) where its
normal points down and leaving (-1) where it points up; the running sum along the column is the mesh's
winding number, and a point is inside where it is > 0. That is exact for closed meshes and robust where
posed LBS meshes fold into themselves (a count of 2 is still inside). The length along z where both
people are inside is integrated exactly, so only x and y are sampled (the voxel-count limit in z).

Column centres exactly on an edge or a vertex (axis-aligned meshes) go by a fixed tie rule, a symbolic
shift of the column by (eps, eps^2), with each edge function computed from the edge's lower-indexed
vertex so that it is exactly antisymmetric: neighbouring triangles never both count a column, nor both
miss it. Kernels in numba (cached on disk, like `synth.raster`); `shared_volume_numpy` does the same in
vectorised numpy where numba is not installed.
"""
from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

import numpy as np

from avatarpose_core.body.interpenetration import as_array
from avatarpose_core.body.shared_volume_numpy import column_crossings_numpy, shared_length_numpy

if TYPE_CHECKING:
    import torch

try:
    import numba
except ImportError:  # the numpy kernels do the same, slower
    numba = None

#: The kernels `pairwise_shared_volume(backend=...)` accepts; the default is the fastest installed.
BACKENDS = ("numba", "numpy") if numba is not None else ("numpy",)
CM3_PER_M3 = 1e6
#: How far (in columns) beyond a triangle's bounding box its column centres are still tested.
MARGIN = 1e-6


def shared_volume(vertices: Sequence[np.ndarray] | np.ndarray | torch.Tensor, faces: np.ndarray | torch.Tensor,
                  voxel: float = 0.01, backend: str | None = None) -> float:
    """Volume (cm^3) inside two people's meshes at once, summed over all pairs of people.

    Args:
        vertices: one (V, 3) array per person (a list, or (P, V, 3); numpy or torch), metres.
        faces: (F, 3) closed, outward-oriented triangles shared by every person's mesh.
        voxel: column spacing (metres) in x and y; z is integrated exactly.
        backend: "numba" or "numpy" (`BACKENDS`); default the fastest installed.
    Raises:
        ValueError: an unknown backend or a voxel that is not positive.
    """
    return float(np.triu(pairwise_shared_volume(vertices, faces, voxel, backend), 1).sum())


def pairwise_shared_volume(vertices: Sequence[np.ndarray] | np.ndarray | torch.Tensor,
                           faces: np.ndarray | torch.Tensor, voxel: float = 0.01,
                           backend: str | None = None) -> np.ndarray:
    """(P, P) symmetric volumes (cm^3) shared by each pair of people's meshes; 0 on the diagonal.

    Same arguments as `shared_volume`.
    """
    backend = BACKENDS[0] if backend is None else backend
    if backend not in BACKENDS:
        raise ValueError(f"shared-volume backend {backend!r} not available; installed: {', '.join(BACKENDS)}")
    if not voxel > 0:
        raise ValueError(f"voxel must be positive, got {voxel}")
    meshes = [as_array(v) for v in vertices]
    tris = as_array(faces, np.int64)
    boxes = [(v.min(0), v.max(0)) for v in meshes]
    out = np.zeros((len(meshes), len(meshes)))
    for a in range(len(meshes)):
        for b in range(a + 1, len(meshes)):
            lo, hi = np.maximum(boxes[a][0], boxes[b][0]), np.minimum(boxes[a][1], boxes[b][1])
            if np.all(hi > lo):
                out[a, b] = out[b, a] = _pair_volume(meshes[a], meshes[b], tris, lo, hi, voxel, backend)
    return out


def _pair_volume(va: np.ndarray, vb: np.ndarray, faces: np.ndarray, lo: np.ndarray, hi: np.ndarray, voxel: float,
                 backend: str) -> float:
    """Shared volume (cm^3) of two meshes, sampled on columns over their bounding boxes' overlap [lo, hi]."""
    nx, ny = (max(1, math.ceil((hi[k] - lo[k]) / voxel)) for k in range(2))
    grid = (float(lo[0]), float(lo[1]), float(voxel), nx, ny)
    if backend == "numba":
        length = _shared_length(*_column_crossings(va, faces, *grid), *_column_crossings(vb, faces, *grid))
    else:
        length = shared_length_numpy(column_crossings_numpy(va, faces, *grid, margin=MARGIN),
                                     column_crossings_numpy(vb, faces, *grid, margin=MARGIN))
    return float(length) * voxel * voxel * CM3_PER_M3


def _jit(fn: Callable) -> Callable:
    """`fn` compiled by numba (cached on disk); `fn` itself where numba is missing (then never called)."""
    return numba.njit(cache=True)(fn) if numba is not None else fn


def _column_crossings(vertices: np.ndarray, faces: np.ndarray, x0: float, y0: float, voxel: float, nx: int,
                      ny: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Crossings of a mesh with the columns, per column sorted by z: starts (nx*ny+1,), z, step (+-1)."""
    counts = np.zeros(nx * ny, np.int64)
    _cover(vertices, faces, x0, y0, voxel, nx, ny, counts, np.empty(0), np.empty(0, np.int64), False)
    starts = np.concatenate([[0], np.cumsum(counts)])
    z, step = np.empty(starts[-1]), np.empty(starts[-1], np.int64)
    _cover(vertices, faces, x0, y0, voxel, nx, ny, starts[:-1].copy(), z, step, True)
    _sort_columns(starts, z, step)
    return starts, z, step


@_jit
def _edge_weight(vertices: np.ndarray, u: int, v: int, px: float, py: float, s: float) -> float:
    """s times the edge function of u -> v at (px, py) (> 0 left of it), computed from the edge's
    lower-indexed end so the twin edge v -> u gets exactly its negative; where it is 0 (on the edge),
    +-1e-300 by whether the column shifted by (eps, eps^2) would be left of the edge or not."""
    a, b, sign = (u, v, s) if u < v else (v, u, -s)
    e = sign * ((vertices[b, 0] - vertices[a, 0]) * (py - vertices[a, 1])
                - (vertices[b, 1] - vertices[a, 1]) * (px - vertices[a, 0]))
    if e != 0.0:
        return e
    dx, dy = s * (vertices[v, 0] - vertices[u, 0]), s * (vertices[v, 1] - vertices[u, 1])
    return 1e-300 if dy < 0 or (dy == 0 and dx > 0) else -1e-300


@_jit
def _cover(vertices: np.ndarray, faces: np.ndarray, x0: float, y0: float, voxel: float, nx: int, ny: int,
           slots: np.ndarray, z_out: np.ndarray, step_out: np.ndarray, fill: bool) -> None:
    """Visit each (triangle, covered column centre): count into `slots` or, with `fill`, write its z and
    step at slots[column] (then advanced). Column (i, j) has index i * ny + j and centre
    (x0 + (i + 0.5) voxel, y0 + (j + 0.5) voxel)."""
    for f in range(faces.shape[0]):
        i0, i1, i2 = faces[f, 0], faces[f, 1], faces[f, 2]
        x_0, x_1, x_2 = vertices[i0, 0], vertices[i1, 0], vertices[i2, 0]
        y_0, y_1, y_2 = vertices[i0, 1], vertices[i1, 1], vertices[i2, 1]
        # the column centres in the bounding box, a hair wider: rounding there is left to the edge tests
        i_lo = max(0, int(math.ceil((min(x_0, x_1, x_2) - x0) / voxel - 0.5 - MARGIN)))
        i_hi = min(nx - 1, int(math.floor((max(x_0, x_1, x_2) - x0) / voxel - 0.5 + MARGIN)))
        j_lo = max(0, int(math.ceil((min(y_0, y_1, y_2) - y0) / voxel - 0.5 - MARGIN)))
        j_hi = min(ny - 1, int(math.floor((max(y_0, y_1, y_2) - y0) / voxel - 0.5 + MARGIN)))
        if i_lo > i_hi or j_lo > j_hi:
            continue
        area2 = (x_1 - x_0) * (y_2 - y_0) - (x_2 - x_0) * (y_1 - y_0)
        if area2 == 0.0:
            continue  # seen edge-on: a shifted column never meets it
        s = 1.0 if area2 > 0 else -1.0
        for i in range(i_lo, i_hi + 1):
            px = x0 + (i + 0.5) * voxel
            for j in range(j_lo, j_hi + 1):
                py = y0 + (j + 0.5) * voxel
                w0 = _edge_weight(vertices, i1, i2, px, py, s)  # weighs corner 0
                w1 = _edge_weight(vertices, i2, i0, px, py, s)
                w2 = _edge_weight(vertices, i0, i1, px, py, s)
                if w0 < 0.0 or w1 < 0.0 or w2 < 0.0:
                    continue
                column = i * ny + j
                if fill:
                    z_out[slots[column]] = (w0 * vertices[i0, 2] + w1 * vertices[i1, 2]
                                            + w2 * vertices[i2, 2]) / (w0 + w1 + w2)
                    step_out[slots[column]] = 1 if s < 0 else -1  # normal pointing down: entering
                slots[column] += 1


@_jit
def _sort_columns(starts: np.ndarray, z: np.ndarray, step: np.ndarray) -> None:
    """Sort each column's crossings by z in place (insertion sort: a column has a handful)."""
    for c in range(starts.shape[0] - 1):
        for k in range(starts[c] + 1, starts[c + 1]):
            zk, sk, m = z[k], step[k], k - 1
            while m >= starts[c] and z[m] > zk:
                z[m + 1], step[m + 1] = z[m], step[m]
                m -= 1
            z[m + 1], step[m + 1] = zk, sk


@_jit
def _shared_length(starts_a: np.ndarray, z_a: np.ndarray, step_a: np.ndarray, starts_b: np.ndarray,
                   z_b: np.ndarray, step_b: np.ndarray) -> float:
    """Total length (m), over all columns, where both winding counts are > 0 (a merge of sorted lists)."""
    total = 0.0
    for c in range(starts_a.shape[0] - 1):
        ia, ea, ib, eb = starts_a[c], starts_a[c + 1], starts_b[c], starts_b[c + 1]
        if ia == ea or ib == eb:
            continue
        wa, wb, last = 0, 0, 0.0
        while ia < ea or ib < eb:
            take_a = ib >= eb or (ia < ea and z_a[ia] <= z_b[ib])
            zc = z_a[ia] if take_a else z_b[ib]
            if wa > 0 and wb > 0:
                total += zc - last
            if take_a:
                wa += step_a[ia]
                ia += 1
            else:
                wb += step_b[ib]
                ib += 1
            last = zc
    return total
