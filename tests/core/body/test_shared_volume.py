"""Volume shared by people's meshes: analytic spheres and boxes, the tie rule on axis-aligned meshes,
self-intersecting meshes, posed bodies pushed into each other, and the numba and numpy kernels agreeing."""
from __future__ import annotations

import numpy as np
import pytest
import torch
import trimesh

from avatarpose_core.body import load_body_model
from avatarpose_core.body.interpenetration import measure_interpenetration
from avatarpose_core.body.shared_volume import BACKENDS, MARGIN, _column_crossings, pairwise_shared_volume, \
    shared_volume
from avatarpose_core.body.shared_volume_numpy import column_crossings_numpy

R = 0.15


@pytest.fixture(scope="module")
def sphere():
    mesh = trimesh.creation.icosphere(subdivisions=4, radius=R)
    return np.asarray(mesh.vertices), np.asarray(mesh.faces)


@pytest.fixture(scope="module")
def cube():
    """The unit cube [0, 1]^3 (each square face split by a diagonal)."""
    mesh = trimesh.creation.box(extents=(1.0, 1.0, 1.0))
    return np.asarray(mesh.vertices) + 0.5, np.asarray(mesh.faces)


@pytest.fixture(scope="module")
def body():
    return load_body_model()


def _lens_cm3(r: float, d: float) -> float:
    """Volume shared by two balls of radius r whose centres are d apart."""
    return np.pi * (4 * r + d) * (2 * r - d) ** 2 / 12 * 1e6


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("voxel", [0.01, 0.005])
@pytest.mark.parametrize("d", [0.05, 0.15, 0.25])
def test_two_spheres_share_the_lens(sphere, d, voxel, backend):
    v, f = sphere
    got = shared_volume([v, v + [d, 0.0, 0.0]], f, voxel=voxel, backend=backend)
    assert got == pytest.approx(_lens_cm3(R, d), rel=0.03)  # the icosphere itself is 0.2 % small


def test_separated_bodies_share_nothing_even_where_their_boxes_overlap(sphere):
    v, f = sphere
    assert shared_volume([v, v + [0.31, 0.0, 0.0]], f) == 0.0  # boxes apart
    diagonal = 0.305 * np.array([1.0, 1.0, 0.0]) / np.sqrt(2)  # boxes overlap, balls 5 mm apart
    assert shared_volume([v, v + diagonal], f) == 0.0


def test_symmetric_with_zero_diagonal_and_the_total_over_pairs(sphere):
    v, f = sphere
    people = [v, v + [0.1, 0.02, 0.0], v + [0.05, 0.2, 0.03]]
    pairs = pairwise_shared_volume(people, f)
    assert pairs.shape == (3, 3) and np.all(np.diag(pairs) == 0)
    np.testing.assert_array_equal(pairs, pairs.T)
    assert pairwise_shared_volume(people[::-1], f)[2, 1] == pairs[0, 1]
    assert np.all(pairs[np.triu_indices(3, 1)] > 0)
    assert shared_volume(np.stack(people), f) == pytest.approx(pairs[np.triu_indices(3, 1)].sum())


def test_boxes_share_their_overlap_exactly(cube):
    """Box faces on grid lines and column centres on the faces' diagonals: still exact."""
    v, f = cube
    got = shared_volume([v, v + [0.375, 0.125, 0.5]], f, voxel=0.125)
    assert got == pytest.approx(0.625 * 0.875 * 0.5 * 1e6, rel=1e-12)


@pytest.mark.parametrize("backend", BACKENDS)
def test_columns_through_edges_and_vertices_enter_once_and_leave_once(cube, backend):
    """Column centres at every multiple of 1/8 hit the cube's corners, edges and diagonals exactly; the
    tie rule counts each as if shifted by (eps, eps^2): the 8 x 8 columns with 0 <= x, y < 1 are inside."""
    v, f = cube
    grid = (-0.0625, -0.0625, 0.125, 10, 10)  # centres at x, y = 0, 1/8, ..., 9/8
    if backend == "numba":
        starts, z, step = _column_crossings(v, f, *grid)
        column = np.repeat(np.arange(100), np.diff(starts))
    else:
        column, z, step = column_crossings_numpy(v, f, *grid, margin=MARGIN)
    order = np.lexsort((z, column))
    column, z, step = column[order], z[order], step[order]
    i, j = np.divmod(np.unique(column), 10)
    assert set(zip(i, j)) == {(a, b) for a in range(8) for b in range(8)}
    assert np.all(np.bincount(column)[np.unique(column)] == 2)
    np.testing.assert_array_equal(step.reshape(-1, 2), [[1, -1]] * 64)
    np.testing.assert_array_equal(z.reshape(-1, 2), [[0.0, 1.0]] * 64)


def test_a_self_intersecting_mesh_counts_its_overlap_once(sphere):
    """Two overlapping balls in one mesh (as a posed LBS mesh folding into itself): inside is their union.

    The other person is two coincident balls of radius 0.5 around both (winding number 2 inside)."""
    v, f = sphere
    faces = np.concatenate([f, f + len(v)])
    folded = np.concatenate([v, v + [0.1, 0.0, 0.0]])
    around = np.concatenate([v, v]) * (0.5 / R) + [0.05, 0.0, 0.0]
    union = 2 * (4 / 3 * np.pi * R ** 3 * 1e6) - _lens_cm3(R, 0.1)
    assert shared_volume([folded, around], faces) == pytest.approx(union, rel=0.03)
    assert trimesh.Trimesh(folded, faces).volume * 1e6 > 1.2 * union  # what the divergence theorem says


def test_a_body_shares_its_whole_volume_with_itself(body):
    v, f = body.v_template.double().numpy(), body.faces.numpy()
    expected = trimesh.Trimesh(v, f, process=False).volume * 1e6  # ~67 litres, closed, no self-intersection
    assert shared_volume([v, v], f, voxel=0.005) == pytest.approx(expected, rel=0.01)


def _facing(body, distance: float) -> tuple[np.ndarray, np.ndarray]:
    """Two people (world Z up, arms lowered) facing each other: the second is the first turned half
    round about the z axis through the origin (near the pelvis) and moved `distance` along -y."""
    pose = torch.zeros(1, 69)
    pose[0, (16 - 1) * 3 + 2], pose[0, (17 - 1) * 3 + 2] = -1.2, 1.2  # shoulders: arms down
    with torch.no_grad():  # facing -y
        a = body(torch.zeros(1, 10), torch.tensor([[np.pi / 2, 0.0, 0.0]]), pose,
                 torch.zeros(1, 3)).vertices[0].double().numpy()
    return a, a * [-1.0, -1.0, 1.0] - [0.0, distance, 0.0]


def test_posed_bodies_pushed_together_share_more_the_further(body):
    f = body.faces.numpy()

    def touching(distance: float) -> bool:  # by the exact depth test, independent of the volume
        a, b = _facing(body, distance)
        return measure_interpenetration(a, f, b).max_depth > 0

    lo, hi = 0.1, 0.6  # overlapping / apart
    for _ in range(10):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if touching(mid) else (lo, mid)
    assert shared_volume(_facing(body, hi + 0.01), f) == 0.0
    pushed = [shared_volume(_facing(body, hi - push), f) for push in (0.03, 0.06)]
    assert 20.0 < pushed[0] < pushed[1] / 1.5
    as_torch = torch.stack([torch.tensor(x) for x in _facing(body, hi - 0.03)])
    assert shared_volume(as_torch, body.faces) == pytest.approx(pushed[0], rel=1e-12)


def test_numba_and_numpy_kernels_agree_on_bodies(body):
    if "numba" not in BACKENDS:
        pytest.skip("numba not installed: nothing to compare the numpy kernels with")
    a, b = _facing(body, 0.15)
    f = body.faces.numpy()
    fast, slow = (shared_volume([a, b], f, backend=k) for k in ("numba", "numpy"))
    assert fast > 100 and fast == pytest.approx(slow, rel=1e-12)
    with pytest.raises(ValueError, match="not available"):
        shared_volume([a, b], f, backend="opencl")


def test_without_numba_the_numpy_kernels_are_used():
    import subprocess
    import sys
    code = ("import sys; sys.modules['numba'] = None; import trimesh; "
            "from avatarpose_core.body import shared_volume as s; assert s.BACKENDS == ('numpy',); "
            "m = trimesh.creation.box(extents=(1, 1, 1)); "
            "v = s.shared_volume([m.vertices, m.vertices + [0.5, 0, 0]], m.faces, voxel=0.125); "
            "assert abs(v - 0.5e6) < 1e-3, v")
    root = __import__("pathlib").Path(__file__).resolve().parents[3]  # this source tree, not an installed one
    subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, timeout=120, cwd=root)
