"""The rasteriser against hand-made triangles: coverage, depth interpolation, occlusion, distortion."""
import numpy as np
import pytest

from avatarpose_core.cameras.camera import Camera
from avatarpose_core.synth.raster import Fragments, interpolate, project_vertices, rasterize, vertex_normals


def inside_triangle(px, py, tri):
    (x0, y0), (x1, y1), (x2, y2) = tri
    d = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0)
    b0 = ((x1 - px) * (y2 - py) - (x2 - px) * (y1 - py)) / d
    b1 = ((x2 - px) * (y0 - py) - (x0 - px) * (y2 - py)) / d
    return (b0 >= 0) & (b1 >= 0) & (1 - b0 - b1 >= 0)


BACKENDS = ["numba", "numpy"]


@pytest.mark.parametrize("backend", BACKENDS)
def test_coverage_is_exactly_the_pixel_centres_inside(backend):
    tri = np.array([[2.3, 1.7], [17.6, 4.2], [6.1, 13.9]])
    frags = rasterize(tri, np.full(3, 2.0), np.array([[0, 1, 2]]), 20, 16, backend=backend)
    rows, cols = np.mgrid[0:16, 0:20]
    expected = inside_triangle(cols.astype(float), rows.astype(float), tri)
    assert expected.sum() > 50
    np.testing.assert_array_equal(frags.covered, expected)
    assert (frags.face[expected] == 0).all() and np.isinf(frags.depth[~expected]).all()
    # Winding does not matter.
    flipped = rasterize(tri[::-1], np.full(3, 2.0), np.array([[0, 1, 2]]), 20, 16, backend=backend)
    np.testing.assert_array_equal(flipped.covered, expected)


def test_depth_is_perspective_correct_on_a_tilted_plane():
    # A plane tilted in depth, seen by a pinhole camera: the rasterised depth must equal the ray/plane
    # intersection at every covered pixel (linear-in-screen interpolation of z would not).
    K = np.array([[100.0, 0, 31.5], [0, 100.0, 23.5], [0, 0, 1]])
    cam = Camera("cam0", K, np.zeros(5), np.eye(3), np.zeros(3), 64, 48)
    X = np.array([[-0.5, -0.4, 1.0], [0.6, -0.4, 3.0], [0.0, 0.5, 2.0]])
    uv, z, valid = project_vertices(cam, X)
    frags = rasterize(uv, z, np.array([[0, 1, 2]]), 64, 48, valid=valid)
    assert frags.covered.sum() > 200
    n = np.cross(X[1] - X[0], X[2] - X[0])
    rows, cols = np.nonzero(frags.covered)
    rays = np.stack([(cols - 31.5) / 100.0, (rows - 23.5) / 100.0, np.ones(len(rows))], 1)
    depth = (n @ X[0]) / (rays @ n)
    np.testing.assert_allclose(frags.depth[rows, cols], depth, rtol=1e-5)
    # Barycentric interpolation of the vertices gives back the 3D point on the ray.
    P = interpolate(frags, np.array([[0, 1, 2]]), X)
    np.testing.assert_allclose(P, rays * depth[:, None], atol=1e-5)
    np.testing.assert_allclose(frags.bary[frags.covered].sum(1), 1.0, atol=1e-6)


@pytest.mark.parametrize("backend", BACKENDS)
def test_nearer_triangle_wins_regardless_of_draw_order(backend):
    uv = np.array([[0, 0], [30, 0], [0, 30], [5, 5], [35, 5], [5, 35.0]])
    faces = np.array([[0, 1, 2], [3, 4, 5]])
    for z, nearer in (([1, 1, 1, 2, 2, 2], 0), ([3, 3, 3, 2, 2, 2], 1)):
        for order in ([0, 1], [1, 0]):
            f = rasterize(uv, np.array(z, float), faces[order], 40, 40, backend=backend)
            overlap = (slice(8, 14), slice(8, 14))
            assert (f.face[overlap] == order.index(nearer)).all()


def test_drawing_into_existing_fragments_depth_tests_and_offsets_ids():
    uv = np.array([[0, 0], [20, 0], [0, 20.0]])
    base = rasterize(uv, np.full(3, 5.0), np.array([[0, 1, 2]]), 24, 24)
    behind = rasterize(uv, np.full(3, 6.0), np.array([[0, 1, 2]]), 24, 24, into=base.copy(), face_offset=100)
    np.testing.assert_array_equal(behind.face, base.face)
    front = rasterize(uv, np.full(3, 4.0), np.array([[0, 1, 2]]), 24, 24, into=base.copy(), face_offset=100)
    assert set(np.unique(front.face)) == {-1, 100}


def test_triangles_behind_the_camera_are_dropped():
    uv = np.array([[0, 0], [20, 0], [0, 20.0]])
    f = rasterize(uv, np.array([1.0, 1.0, -1.0]), np.array([[0, 1, 2]]), 24, 24)
    assert not f.covered.any()


def test_distorted_projection_of_vertices_matches_camera_project():
    K = np.array([[120.0, 0, 63.5], [0, 120.0, 47.5], [0, 0, 1]])
    cam = Camera("cam0", K, np.array([-0.12, 0.03, 1e-3, -1e-3, 0.0]), np.eye(3), np.zeros(3), 128, 96)
    X = np.random.default_rng(0).uniform([-1, -0.8, 2], [1, 0.8, 4], (50, 3))
    uv, z, valid = project_vertices(cam, X)
    np.testing.assert_allclose(uv, cam.project(X), atol=1e-9)
    np.testing.assert_allclose(z, X[:, 2])
    assert valid.all()


def test_bad_faces_are_refused():
    with pytest.raises(ValueError, match="outside"):
        rasterize(np.zeros((3, 2)), np.ones(3), np.array([[0, 1, 3]]), 8, 8)
    with pytest.raises(ValueError, match="target fragments"):
        rasterize(np.zeros((3, 2)), np.ones(3), np.array([[0, 1, 2]]), 8, 8, into=Fragments.empty(4, 4))


def test_vertex_normals_of_a_sphere_point_outwards():
    import trimesh
    m = trimesh.creation.icosphere(subdivisions=2)
    n = vertex_normals(np.asarray(m.vertices), np.asarray(m.faces))
    v = np.asarray(m.vertices)
    cos = np.einsum("ij,ij->i", n, v / np.linalg.norm(v, axis=1, keepdims=True))
    assert cos.min() > 0.99


@pytest.mark.parametrize("centre", [(0.0, 0.0, 3.0), (1.3, 0.9, 3.0)])
def test_distorted_silhouette_matches_ray_casting(centre):
    # A sphere seen through a strongly distorted lens: the rasterised silhouette (vertices projected with
    # distortion, straight edges) equals the exact one from undistorted pixel rays, up to boundary pixels.
    import trimesh
    K = np.array([[220.0, 0, 127.5], [0, 220.0, 95.5], [0, 0, 1]])
    cam = Camera("cam0", K, np.array([-0.15, 0.05, 1e-3, -1e-3, 0.0]), np.eye(3), np.zeros(3), 256, 192)
    m = trimesh.creation.icosphere(subdivisions=4)
    centre = np.array(centre)
    uv, z, ok = project_vertices(cam, np.asarray(m.vertices) * 0.4 + centre)
    frags = rasterize(uv, z, np.asarray(m.faces), 256, 192, valid=ok)
    rows, cols = np.mgrid[0:192, 0:256]
    origin, d = cam.rays(np.stack([cols.ravel(), rows.ravel()], 1).astype(float))
    oc = origin - centre
    b = (d * oc).sum(1)
    truth = ((b * b - (oc * oc).sum(1) + 0.16) >= 0).reshape(192, 256)
    wrong = truth != frags.covered
    assert truth.sum() > 2000 and wrong.sum() < 0.005 * truth.sum()
    import cv2
    edge = cv2.morphologyEx(truth.astype(np.uint8), cv2.MORPH_GRADIENT, np.ones((3, 3), np.uint8)) > 0
    assert not (wrong & ~edge).any()


def test_numpy_kernel_gives_the_same_fragments_as_numba():
    from avatarpose_core.synth.raster import BACKENDS
    if "numba" not in BACKENDS:
        pytest.skip("numba not installed: nothing to compare the numpy kernel with")
    rng = np.random.default_rng(0)
    V, F = 300, 400
    uv = rng.uniform(-10, 74, (V, 2))
    z = rng.uniform(0.5, 5.0, V)
    z[:5] = -1.0  # some vertices behind the camera
    faces = rng.integers(0, V, (F, 3))
    faces[:50] = faces[:50] // 30 * 30 + np.array([0, 5, 11])  # compact triangles too
    results = []
    for backend in ("numba", "numpy"):
        base = rasterize(uv, z + 2.0, faces[:100], 64, 48, backend=backend)  # something to draw over
        results.append(rasterize(uv, z, faces, 64, 48, into=base, face_offset=1000, backend=backend))
    a, b = results
    assert a.covered.mean() > 0.5
    np.testing.assert_array_equal(a.face, b.face)
    np.testing.assert_allclose(a.depth, b.depth, rtol=1e-6)
    np.testing.assert_allclose(a.bary, b.bary, atol=1e-5)
    with pytest.raises(ValueError, match="not available"):
        rasterize(uv, z, faces, 64, 48, backend="opengl")


def test_without_numba_the_numpy_kernel_is_used():
    import subprocess
    import sys
    code = ("import sys; sys.modules['numba'] = None; import numpy as np; "
            "from avatarpose_core.synth import raster; assert raster.BACKENDS == ('numpy',); "
            "f = raster.rasterize(np.array([[1., 1], [9, 1], [1, 9]]), np.ones(3), np.array([[0, 1, 2]]), 12, 12); "
            "assert f.covered.sum() == 45, f.covered.sum()")
    subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, timeout=120)
