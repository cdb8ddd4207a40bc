"""Interpenetration depth of closed meshes, against the winding-number reference and known spheres."""

import numpy as np
import pytest
import trimesh

from avatarpose_core.synth.contact import MeshProbe, pair_penetration, separate_people, winding_numbers


@pytest.fixture(scope="module")
def sphere():
    mesh = trimesh.creation.icosphere(subdivisions=4, radius=0.1)
    return np.asarray(mesh.vertices), np.asarray(mesh.faces)


def test_depths_of_points_in_a_sphere(sphere):
    v, f = sphere
    rng = np.random.default_rng(0)
    points = rng.normal(size=(600, 3)) * 0.08
    depth = MeshProbe(v, f).depths(points)
    r = np.linalg.norm(points, axis=1)
    inside = winding_numbers(points, v, f) > 0.5
    # depths deeper than one edge (~1 cm) are never missed; the sphere is polygonal to ~0.2 mm
    deep = np.clip(0.1 - r, 0, None) > 0.012
    assert np.array_equal(depth[deep] > 0, inside[deep])
    assert np.abs(depth[deep] - (0.1 - r[deep])).max() < 5e-4
    assert np.all(depth[~inside] == 0)


@pytest.mark.parametrize("offset,expected", [(0.25, 0.0), (0.17, 0.03), (0.15, 0.05)])
def test_pair_penetration_of_two_spheres(sphere, offset, expected):
    v, f = sphere
    assert pair_penetration(v, v + [offset, 0, 0], f) == pytest.approx(expected, abs=1e-3)


def test_separation_brings_every_frame_under_the_tolerance(sphere):
    v, f = sphere
    frames = np.stack([v + [o, 0.0, 0.0] for o in (0.25, 0.18, 0.15, 0.19)])  # person B per frame
    verts = np.stack([np.repeat(v[None], 4, axis=0), frames])
    shifts, before, after = separate_people(verts, f, tolerance=0.01)
    assert before.max() == pytest.approx(0.05, abs=1e-3)
    assert after.max() <= 0.01
    assert np.all(shifts[..., 2] == 0)  # horizontal only: feet stay on the floor
    assert np.abs(np.diff(shifts[1, :, 0])).max() < 0.05  # smoothed over time


def test_body_meshes_agree_with_the_body_packages_measure():
    """Two bodies face to face, chests overlapping: the same depths as body.interpenetration's
    (which visits every candidate point) wherever a point is deeper than a few millimetres."""
    torch = pytest.importorskip("torch")
    from avatarpose_core.body import load_body_model
    from avatarpose_core.body.interpenetration import penetration_depths

    model = load_body_model()
    with torch.no_grad():  # standing in the world, facing -y
        a = model(torch.zeros(1, 10), torch.tensor([[np.pi / 2, 0.0, 0.0]]), torch.zeros(1, 69),
                  torch.zeros(1, 3)).vertices[0].double()
    half_turn = torch.tensor([[-1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 1.0]], dtype=torch.float64)
    centre = a.mean(0)
    b = (a - centre) @ half_turn.T + centre - torch.tensor([0.0, 0.14, 0.0], dtype=torch.float64)
    faces = model.faces
    points = a[torch.nonzero(((a >= b.amin(0)) & (a <= b.amax(0))).all(-1)).squeeze(-1)]
    reference = penetration_depths(points, b, faces).numpy()
    ours = MeshProbe(b.numpy(), faces.numpy()).depths(points.numpy())
    assert reference.max() > 0.02  # the chests do overlap
    deep = reference > 0.005
    # both take the nearest face among those round the nearest vertices (we visit 4, it visits 8)
    assert np.abs(ours[deep] - reference[deep]).max() < 5e-4
    assert ours.max() == pytest.approx(reference.max(), abs=5e-4)
