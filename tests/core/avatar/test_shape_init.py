import numpy as np
import pytest
import torch
from conftest import look_at_camera, toy_pose

from avatarpose_core.avatar.deformer import canonical_vertices, pose_bodies
from avatarpose_core.avatar.encoding import HashGridConfig
from avatarpose_core.avatar.field import CanonicalField, FieldConfig
from avatarpose_core.avatar.shape_init import fit_field_to_body, inside_labels, vertex_normals
from avatarpose_core.avatar.views import TrainingView, visible_vertex_colours
from avatarpose_core.body import load_body_model

pytestmark = pytest.mark.usefixtures("single_thread")


@pytest.fixture(scope="module")
def body_model():
    return load_body_model()


def test_field_fitted_to_the_body_is_solid_inside_empty_outside_and_coloured(body_model):
    torch.manual_seed(0)
    canon = canonical_vertices(body_model, torch.zeros(1, 10), 0.5)[0]
    field = CanonicalField(FieldConfig(encoding=HashGridConfig(levels=8, log2_hashmap_size=14)), canon)
    colours = np.tile([[0.9, 0.2, 0.1]], (len(canon), 1))
    seen = np.ones(len(canon), dtype=bool)
    accuracy = fit_field_to_body(field, canon, body_model.faces, 150, colours, seen, batch=1024)
    assert accuracy > 0.85  # on the last batch of fresh points (never seen before)
    v = canon.double().numpy()
    n = vertex_normals(v, body_model.faces.numpy())
    probe = np.concatenate([v[::50] - 0.02 * n[::50], v[::50] + 0.03 * n[::50]])
    inside, _ = inside_labels(probe, v, n)
    sigma, rgb = field(torch.as_tensor(probe, dtype=torch.float32))
    alpha = 1 - torch.exp(-torch.relu(sigma) * 0.01)
    assert ((alpha > 0.5).numpy() == inside).mean() > 0.85
    assert torch.allclose(rgb[torch.as_tensor(inside)].mean(0), torch.tensor([0.9, 0.2, 0.1]), atol=0.1)


def test_vertex_colours_come_from_the_image_and_respect_occlusion(toy_body):
    cam = look_at_camera("cam0", [3.0, 0.0, 1.0], [0.0, 0.0, 1.0], 160, 160, 250.0)  # ~1 cm pixels
    near, far = (pose_bodies(toy_body, *toy_pose(x, 0.0))[0] for x in (0.5, -0.5))
    image = np.zeros((160, 160, 3))
    image[:, :80] = [1.0, 0.0, 0.0]  # left half red, right half blue
    image[:, 80:] = [0.0, 0.0, 1.0]
    o = torch.zeros(160 * 160, 3)
    view = TrainingView(0, "cam0", cam, 160, 160, torch.as_tensor(image, dtype=torch.float32).reshape(-1, 3),
                        torch.ones(160 * 160), o, o, torch.arange(160 * 160))
    verts = [near.vertices.numpy().astype(np.float64), far.vertices.numpy().astype(np.float64)]
    colours, seen = visible_vertex_colours(verts, view)
    uv = cam.project(verts[0])
    left = seen[0] & (uv[:, 0] < 79.4)
    assert left.sum() > 50 and np.allclose(colours[0][left], [1.0, 0.0, 0.0])
    # the near person's camera-facing side is seen, its back is not; the far person hides behind it
    side = (verts[0][:, 2] > 0.9) & (verts[0][:, 2] < 1.4)  # the torso's side wall (no end caps)
    front, back = side & (verts[0][:, 0] > 0.6), side & (verts[0][:, 0] < 0.4)  # radius 13 cm around x = 0.5
    assert seen[0][front].mean() > 0.8 and seen[0][back].mean() < 0.1
    assert seen[1].mean() < 0.15
