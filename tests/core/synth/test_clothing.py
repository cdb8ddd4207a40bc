"""Loose clothing and subdivision of the rendered people: the cameras see a body the estimator does not
fit, while the ground truth and the detector stay the underlying body's."""
from pathlib import Path

import numpy as np
import pytest
import torch

from avatarpose_core.synth.clothing import clothing_offsets, dress, sample_style
from avatarpose_core.synth.errors import SynthError
from avatarpose_core.synth.raster import project_vertices, rasterize
from avatarpose_core.synth.scene import SceneConfig, make_scene, person_mesh, pose_people
from avatarpose_core.synth.surface import mesh_edges, midpoint_subdivision, smooth_on_mesh
from avatarpose_core.synth.texture import sample_appearances

#: Every array of a small bare-body scene, written by the code before clothing existed (commit c852a05)
#: as `scene_arrays(make_scene(BARE_CONFIG, motion=<the first 2 frames of pair_motion>))`.
REFERENCE = Path(__file__).parent / "data" / "bare_body_scene.npz"
BARE_CONFIG = SceneConfig(cameras=2, frames=2, width=64, height=48, detector_noise="clean", seed=4)
SMALL = dict(cameras=3, frames=2, width=96, height=72, detector_noise="clean", image_noise=0.0, seed=3)
ARMS_AND_LEGS = (1, 2, 4, 5, 16, 17, 18, 19)  # thighs, shins, upper arms, forearms (skinning joints)
BARE_SKIN = (15, 20, 21, 22, 23, 7, 8, 10, 11)  # head, hands, feet


def scene_arrays(capture) -> dict[str, np.ndarray]:
    out = {}
    for t, frame in enumerate(capture.frames):
        for name, view in frame.views.items():
            out[f"image_{t}_{name}"], out[f"mask_{t}_{name}"] = view.image, view.mask
            out[f"instance_{t}_{name}"], out[f"depth_{t}_{name}"] = capture.instance[t][name], capture.depth[t][name]
            out[f"keypoints_{t}_{name}"] = np.stack([k.points for k in view.keypoints])
            out[f"owner_{t}_{name}"] = np.array(capture.detection_owner[t][name])
        out[f"gt_keypoints_{t}"] = capture.gt_keypoints[t]
    return out


@pytest.fixture(scope="module")
def rest(body_model):
    zero = torch.zeros(1, 3)
    out = body_model(torch.zeros(1, 10), zero, torch.zeros(1, 69), zero)
    return (out.vertices[0].numpy().astype(np.float64), out.joints[0].numpy().astype(np.float64),
            body_model.lbs_weights.numpy(), body_model.faces.numpy().astype(np.int64))


@pytest.fixture(scope="module")
def bare_and_clothed(body_model, pair_motion):
    return [make_scene(SceneConfig(**SMALL, clothing=c), body_model=body_model, motion=pair_motion)
            for c in (0.0, 0.04)]


def test_no_clothing_renders_what_the_bare_body_rendered_before(body_model, pair_motion):
    ref = np.load(REFERENCE)
    now = scene_arrays(make_scene(BARE_CONFIG, body_model=body_model, motion=pair_motion))
    assert sorted(now) == sorted(ref.files)
    for key in ref.files:
        assert now[key].dtype == ref[key].dtype and now[key].shape == ref[key].shape, key
        if key.startswith(("image", "mask", "instance", "owner")):
            np.testing.assert_array_equal(now[key], ref[key], err_msg=key)
        else:  # floats: equal here; the tolerance only spares other CPUs' rounding of the body model
            np.testing.assert_allclose(now[key], ref[key], rtol=1e-6, atol=1e-6, err_msg=key)


def test_offsets_are_outward_smooth_and_follow_the_garments(rest):
    rest_v, rest_j, weights, faces = rest
    edges, _ = mesh_edges(faces)
    length = np.linalg.norm(rest_v[edges[:, 0]] - rest_v[edges[:, 1]], axis=1)
    part = weights.argmax(axis=1)
    amplitude = 0.03
    np.testing.assert_array_equal(clothing_offsets(0.0, sample_style(np.random.default_rng(0)), weights, faces,
                                                   rest_v, rest_j), 0.0)
    for k in range(6):
        style = sample_style(np.random.default_rng(k), short_sleeves=bool(k % 2))
        offsets = clothing_offsets(amplitude, style, weights, faces, rest_v, rest_j)
        assert offsets.shape == (len(rest_v),) and (offsets >= 0).all()
        step = np.abs(offsets[edges[:, 0]] - offsets[edges[:, 1]])
        assert step.max() < 0.3 * amplitude  # no spikes: neighbours differ by a fraction of the amplitude
        # ... and the clothed surface slopes gently against the body (slack for the mesh's millimetre edges).
        assert (step <= 0.5 * length + 0.05 * amplitude).all()
        torso = offsets[np.isin(part, (0, 3, 6, 9))].mean()
        assert 0.5 * amplitude < torso < 1.5 * amplitude
        assert torso > offsets[np.isin(part, ARMS_AND_LEGS)].mean()
        assert offsets[np.isin(part, BARE_SKIN)].mean() < 0.1 * amplitude


def test_styles_and_offsets_are_person_specific_and_seeded(rest):
    rest_v, rest_j, weights, faces = rest
    fields = [clothing_offsets(0.03, sample_style(np.random.default_rng(s)), weights, faces, rest_v, rest_j)
              for s in (1, 1, 2)]
    np.testing.assert_array_equal(fields[0], fields[1])
    assert np.abs(fields[0] - fields[2]).max() > 0.005


def test_dress_moves_vertices_along_their_normals(rest):
    rest_v, _, _, faces = rest
    offsets = np.full(len(rest_v), 0.02)
    moved = dress(rest_v, faces, offsets)
    np.testing.assert_allclose(np.linalg.norm(moved - rest_v, axis=1), 0.02)
    # Outward: the clothed surface is farther from the body's centre over the chest.
    centre = rest_v.mean(axis=0)
    front = np.argmax(rest_v[:, 2])
    assert np.linalg.norm(moved[front] - centre) > np.linalg.norm(rest_v[front] - centre)


def silhouette(mesh, camera):
    uv, z, ok = project_vertices(camera, mesh.vertices)
    return rasterize(uv, z, mesh.faces, camera.width, camera.height, valid=ok)


def test_clothed_people_are_larger_in_every_view_with_the_same_ground_truth(bare_and_clothed, body_model,
                                                                          pair_motion):
    bare, clothed = bare_and_clothed
    faces = body_model.faces.numpy().astype(np.int64)
    looks = sample_appearances(2, np.random.default_rng(SMALL["seed"]))  # as make_scene draws them
    people = {c: pose_people(pair_motion, 2, body_model, "body25", looks, c) for c in (0.0, 0.04)}
    for t in range(2):
        np.testing.assert_array_equal(clothed.gt_keypoints[t], bare.gt_keypoints[t])
        for a, b in zip(clothed.ground_truth[t].people, bare.ground_truth[t].people):
            np.testing.assert_array_equal(a.joints, b.joints)
            np.testing.assert_array_equal(a.body_pose, b.body_pose)
        for name, cam in clothed.cameras.items():
            np.testing.assert_array_equal(cam.K, bare.cameras[name].K)  # clothing draws from its own seeds
            solos = []
            for k in range(2):
                was = silhouette(person_mesh(people[0.0][k], t, faces), cam).covered
                now = silhouette(person_mesh(people[0.04][k], t, faces), cam).covered
                assert (was & ~now).sum() <= 3  # a superset, up to a few edge pixels
                assert now.sum() > 1.1 * was.sum()
                solos.append(now)
            # What the cameras see is the clothed people: masks and instance maps come from them.
            union = clothed.frames[t].views[name].mask > 0
            np.testing.assert_array_equal(union, solos[0] | solos[1])
            np.testing.assert_array_equal(clothed.instance[t][name] >= 0, union)
            assert not (clothed.instance[t][name] == 0)[~solos[0]].any()
            # Where a bare body was seen, the clothed surface is nearer the camera, never behind it.
            seen = bare.instance[t][name] >= 0
            assert (clothed.depth[t][name][seen] <= bare.depth[t][name][seen] + 1e-4).mean() > 0.99
            # The detector still sees the skeleton under the clothes (exact with the clean detector).
            np.testing.assert_allclose(np.stack([d.points for d in clothed.frames[t].views[name].keypoints]),
                                       np.stack([d.points for d in bare.frames[t].views[name].keypoints]))


def test_same_seed_same_clothed_scene(body_model, pair_motion):
    config = SceneConfig(cameras=2, frames=1, width=64, height=48, clothing=0.03, seed=5)
    a, b = (scene_arrays(make_scene(config, body_model=body_model, motion=pair_motion)) for _ in range(2))
    for key in a:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)


def test_subdivision_splits_every_face_in_four_and_keeps_the_surface(rest, body_model, pair_motion):
    rest_v, _, _, faces = rest
    sub = midpoint_subdivision(faces, len(rest_v))
    edges, _ = mesh_edges(faces)
    assert sub.faces.shape == (4 * len(faces), 3) and len(sub.edges) == len(edges)
    fine = sub.vertex_values(rest_v)
    normal = lambda v, f: np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])  # noqa: E731
    coarse_n = normal(rest_v, faces)[sub.parent]
    fine_n = normal(fine, sub.faces)
    np.testing.assert_allclose(fine_n, coarse_n / 4, atol=1e-9)  # same plane, same winding, a quarter of the area
    # Rendered subdivided without clothing, the people cover the same pixels but at triangle edges.
    bare, fine = (make_scene(SceneConfig(cameras=2, frames=1, width=96, height=72, subdivide=s), body_model=body_model,
                             motion=pair_motion) for s in (False, True))
    for name in bare.cameras:
        diff = bare.frames[0].views[name].mask != fine.frames[0].views[name].mask
        assert diff.sum() <= 4


def test_smoothing_keeps_bounds_and_constants():
    faces = np.array([[0, 1, 2], [0, 2, 3], [0, 3, 1], [1, 3, 2]])  # a tetrahedron
    np.testing.assert_allclose(smooth_on_mesh(np.full(4, 0.7), faces, 5), 0.7)
    spike = smooth_on_mesh(np.array([1.0, 0.0, 0.0, 0.0]), faces, 3)
    assert (spike >= 0).all() and spike.max() < 1.0 and np.isclose(spike.sum(), 1.0)


def test_bad_clothing_is_refused():
    for bad in (-0.01, float("nan"), 0.5):
        with pytest.raises(SynthError, match="clothing"):
            SceneConfig(clothing=bad).validate()
