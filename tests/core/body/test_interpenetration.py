"""Interpenetration depth between meshes: analytic spheres, posed bodies, and the fast probe against the
exact reference (winding numbers for inside-ness, every face for the distance)."""
from __future__ import annotations

import numpy as np
import pytest
import torch
import trimesh

from avatarpose_core.body import load_body_model
from avatarpose_core.body.interpenetration import (
    MeshProbe,
    closest_point_on_triangle,
    measure_interpenetration,
    pair_penetration,
    winding_numbers,
)


@pytest.fixture(scope="module")
def sphere():
    mesh = trimesh.creation.icosphere(subdivisions=4, radius=0.1)
    return np.asarray(mesh.vertices), np.asarray(mesh.faces)


@pytest.fixture(scope="module")
def body():
    return load_body_model()


def _posed(body, transl, seed):
    g = torch.Generator().manual_seed(seed)
    batch = len(transl)
    pose = 0.4 * torch.randn(batch, 69, generator=g)
    with torch.no_grad():
        out = body(torch.zeros(batch, 10), torch.zeros(batch, 3), pose, torch.tensor(transl, dtype=torch.float32))
    return out.vertices.double().numpy()


def _face_to_face(body, distance: float) -> tuple[np.ndarray, np.ndarray]:
    """Two standing bodies (world Z up) facing each other, centroids `distance` metres apart along y."""
    with torch.no_grad():  # facing -y
        a = body(torch.zeros(1, 10), torch.tensor([[np.pi / 2, 0.0, 0.0]]), torch.zeros(1, 69),
                 torch.zeros(1, 3)).vertices[0].double().numpy()
    centre = a.mean(0)
    b = (a - centre) * [-1.0, -1.0, 1.0] + centre - [0.0, distance, 0.0]  # half a turn about z
    return a, b


def _distance_to_surface(points: np.ndarray, vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Brute force: distance of each point to the nearest of all faces."""
    tri = vertices[faces][None]
    out = [np.linalg.norm(p[:, None] - closest_point_on_triangle(p[:, None], tri[..., 0, :], tri[..., 1, :],
                                                                 tri[..., 2, :])[0], axis=-1).min(1)
           for p in np.array_split(points, max(1, len(points) // 16))]
    return np.concatenate(out)


def test_depths_of_points_in_a_sphere(sphere):
    v, f = sphere
    points = np.random.default_rng(0).normal(size=(600, 3)) * 0.08
    r = np.linalg.norm(points, axis=1)
    inside = winding_numbers(points, v, f) > 0.5
    probe = MeshProbe(v, f)
    fast, every = probe.depths(points), probe.depths(points, shallow=True)
    # the fast path never misses depths deeper than one edge (~1 cm); the sphere is polygonal to ~0.2 mm
    deep = np.clip(0.1 - r, 0, None) > 0.012
    assert np.array_equal(fast[deep] > 0, inside[deep])
    assert np.abs(fast[deep] - (0.1 - r[deep])).max() < 5e-4
    assert np.all(fast[~inside] == 0)
    assert np.array_equal(every > 0, inside)  # with shallow points: every point
    assert np.abs(every[inside] - (0.1 - r[inside])).max() < 5e-4
    assert np.all(every[fast > 0] == fast[fast > 0])


@pytest.mark.parametrize("offset,expected", [(0.25, 0.0), (0.17, 0.03), (0.15, 0.05)])
def test_pair_penetration_of_two_spheres(sphere, offset, expected):
    v, f = sphere
    assert pair_penetration(v, v + [offset, 0, 0], f) == pytest.approx(expected, abs=1e-3)


def test_overlapping_spheres_penetrate_by_the_overlap(sphere):
    v, f = sphere
    report = measure_interpenetration(v, f, v + [0.15, 0.0, 0.0])
    assert report.max_depth == pytest.approx(0.05, abs=1e-3)  # the nearest pole is 5 cm inside the other
    assert report.a_in_b_max == pytest.approx(report.b_in_a_max, abs=1e-4)
    assert report.num_penetrating > 0 and 0 < report.mean_depth < report.max_depth
    apart = measure_interpenetration(v, f, v + [0.205, 0.0, 0.0])
    assert apart.max_depth == 0.0 and apart.num_penetrating == 0 and apart.mean_depth == 0.0


def test_torch_inputs_give_the_same_figures(sphere):
    v, f = sphere
    as_numpy = measure_interpenetration(v, f, v + [0.15, 0.0, 0.0])
    as_torch = measure_interpenetration(torch.tensor(v, dtype=torch.float32, requires_grad=True),
                                        torch.tensor(f), torch.tensor(v + [0.15, 0.0, 0.0]))
    assert isinstance(as_torch.max_depth, float) and isinstance(as_torch.num_penetrating, int)
    assert as_torch.max_depth == pytest.approx(as_numpy.max_depth, abs=1e-6)
    assert abs(as_torch.num_penetrating - as_numpy.num_penetrating) <= 2  # float32 rounding at the surface


def test_arms_of_two_bodies_side_by_side(body):
    """Two T-posed people 1.2 m apart: arms at different heights miss, arms 5 cm apart intersect."""
    def report(shift):
        with torch.no_grad():
            v = body(torch.zeros(2, 10), torch.zeros(2, 3), torch.zeros(2, 69),
                     torch.tensor([[0.0, 0.0, 0.0], shift])).vertices
        return measure_interpenetration(v[0], body.faces, v[1])

    assert report([1.2, 0.15, 0.0]).num_penetrating == 0
    crossing = report([1.2, 0.05, 0.0])
    assert 0.015 < crossing.max_depth < 0.08  # an arm is ~0.08 m thick
    assert crossing.num_penetrating > 50
    assert crossing.a_in_b_max > 0 and crossing.b_in_a_max > 0


def test_every_point_test_agrees_with_winding_numbers_and_brute_force(body):
    a, b = _posed(body, [[0.0, 0.0, 0.0], [0.05, 0.0, 0.1]], seed=1)
    faces = body.faces.numpy()
    points = a[::70]
    depth = MeshProbe(b, faces).depths(points, shallow=True)
    inside = winding_numbers(points, b, faces) > 0.5
    assert inside.sum() > 5 and (~inside).sum() > 5
    assert np.array_equal(depth > 0, inside)
    brute = _distance_to_surface(points[inside], b, faces)
    near = brute < 0.1  # the local search is exact near the surface, where contact is judged
    assert near.sum() > 5
    np.testing.assert_allclose(depth[inside][near], brute[near], atol=1e-9)


def test_fast_path_agrees_with_the_exact_reference_on_touching_bodies(body):
    """Face to face, centroids 14 cm apart (up to 2.5 cm deep): the fast probe (shallow points skipped)
    finds every vertex deeper than one edge that winding numbers call inside, at the brute-force depth."""
    a, b = _face_to_face(body, 0.14)
    faces = body.faces.numpy()
    points = a[np.all((a > b.min(0)) & (a < b.max(0)), axis=1)][::10]
    fast = MeshProbe(b, faces).depths(points)
    inside = winding_numbers(points, b, faces) > 0.5
    exact = np.zeros(len(points))
    exact[inside] = _distance_to_surface(points[inside], b, faces)
    assert exact.max() > 0.02  # the chests do overlap
    deep = exact > 0.012
    assert deep.sum() > 10
    np.testing.assert_allclose(fast[deep], exact[deep], atol=5e-4)
    assert np.all(fast[~inside] == 0)
    assert fast.max() == pytest.approx(exact.max(), abs=5e-4)
