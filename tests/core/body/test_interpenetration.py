"""Interpenetration depth between meshes: analytic spheres, posed bodies, agreement with winding numbers."""
from __future__ import annotations

import pytest
import torch
import trimesh

from avatarpose_core.body import load_body_model
from avatarpose_core.body.interpenetration import (
    MeshQuery,
    _closest_points_on_triangles,
    measure_interpenetration,
    signed_distances,
    winding_numbers,
)


@pytest.fixture(scope="module")
def sphere():
    mesh = trimesh.creation.icosphere(subdivisions=3, radius=1.0)
    return torch.tensor(mesh.vertices, dtype=torch.float32), torch.tensor(mesh.faces, dtype=torch.long)


@pytest.fixture(scope="module")
def body():
    return load_body_model()


def _posed(body, transl, seed):
    g = torch.Generator().manual_seed(seed)
    batch = transl.shape[0]
    pose = 0.4 * torch.randn(batch, 69, generator=g)
    return body(torch.zeros(batch, 10), torch.zeros(batch, 3), pose, transl).vertices


def test_signed_distance_of_a_sphere_matches_the_analytic_one(sphere):
    vertices, faces = sphere
    g = torch.Generator().manual_seed(0)
    directions = torch.nn.functional.normalize(torch.randn(400, 3, generator=g), dim=-1)
    radii = torch.rand(400, 1, generator=g) * 0.8 + 0.6  # 0.6 .. 1.4, deep points excluded
    sd = signed_distances(directions * radii, MeshQuery.build(vertices, faces))
    assert torch.allclose(sd, radii.squeeze(1) - 1.0, atol=0.012)  # icosphere chord error ~ 0.01
    clear = (radii.squeeze(1) - 1.0).abs() > 0.012
    assert torch.equal((sd < 0)[clear], (radii.squeeze(1) < 1.0)[clear])


def test_overlapping_spheres_penetrate_by_the_overlap(sphere):
    vertices, faces = sphere
    report = measure_interpenetration(vertices, faces, vertices + torch.tensor([1.5, 0.0, 0.0]))
    assert report.max_depth == pytest.approx(0.5, abs=0.01)  # the nearest pole is 0.5 inside the other
    assert report.a_in_b_max == pytest.approx(report.b_in_a_max, abs=1e-4)
    assert report.num_penetrating > 0 and 0 < report.mean_depth < report.max_depth
    apart = measure_interpenetration(vertices, faces, vertices + torch.tensor([2.05, 0.0, 0.0]))
    assert apart.max_depth == 0.0 and apart.num_penetrating == 0 and apart.mean_depth == 0.0


def test_arms_of_two_bodies_side_by_side(body):
    """Two T-posed people 1.2 m apart: arms at different heights miss, arms 5 cm apart intersect."""
    z = torch.zeros

    def report(shift):
        vertices = body(z(2, 10), z(2, 3), z(2, 69), torch.tensor([[0.0, 0.0, 0.0], shift])).vertices
        return measure_interpenetration(vertices[0], body.faces, vertices[1])

    assert report([1.2, 0.15, 0.0]).num_penetrating == 0
    crossing = report([1.2, 0.05, 0.0])
    assert 0.015 < crossing.max_depth < 0.08  # an arm is ~0.08 m thick
    assert crossing.num_penetrating > 50
    assert crossing.a_in_b_max > 0 and crossing.b_in_a_max > 0


def test_inside_test_agrees_with_winding_numbers_and_depth_with_brute_force(body):
    a, b = _posed(body, torch.tensor([[0.0, 0.0, 0.0], [0.05, 0.0, 0.1]]), seed=1)
    points = a[::70]
    sd = signed_distances(points, MeshQuery.build(b, body.faces))
    inside = winding_numbers(points, b, body.faces) > 0.5
    assert inside.sum() > 5 and (~inside).sum() > 5
    assert torch.equal(sd < 0, inside)
    tri = b[body.faces]
    q, _ = _closest_points_on_triangles(points[:, None], tri[None, :, 0], tri[None, :, 1], tri[None, :, 2])
    brute = (points[:, None] - q).norm(dim=-1).amin(1)
    near = brute < 0.1  # the local search is exact near the surface, where contact is judged
    assert torch.allclose(sd.abs()[near], brute[near], atol=1e-5)


def test_signed_distance_is_differentiable(sphere):
    vertices, faces = sphere
    points = torch.tensor([[0.0, 0.0, 0.9], [0.3, 0.0, 1.2]], requires_grad=True)
    signed_distances(points, MeshQuery.build(vertices, faces)).sum().backward()
    assert torch.isfinite(points.grad).all()
    assert points.grad[:, 2].gt(0.5).all()  # moving outwards increases the distance
