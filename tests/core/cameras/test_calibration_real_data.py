"""Readers on the real calibrations in ../shared/data, checked by projecting real ground truth."""
import glob
import json

import numpy as np
import pytest
import scipy.io

from avatarpose_core.cameras import (
    PANOPTIC_TO_Z_UP, read_4da_calibration, read_panoptic_calibration, read_voxelpose_calibration)

SHELF_SIZE, CAMPUS_SIZE, PANOPTIC_HD_SIZE = (1032, 776), (360, 288), (1920, 1080)
FASTERVOXELPOSE_DEMO_CAMERAS = ["00_03", "00_06", "00_12", "00_13", "00_23"]  # its views 0..4


def actors_gt(path):
    """actorsGT.mat -> list of (actor, frame, (14, 3) metres, [per-camera (14, 2) pixels])."""
    mat = scipy.io.loadmat(path)
    out = []
    for a, (frames3d, frames2d) in enumerate(zip(mat["actor3D"][0], mat["actor2D"][0])):
        for f in range(frames3d.shape[0]):
            X, views = frames3d[f, 0], frames2d[f, 0]
            if X.size and views.size:
                out.append((a, f, X, [np.asarray(v, dtype=np.float64) for v in views[0]]))
    return out


@pytest.mark.parametrize("dataset, size, tolerance_px", [("shelf", SHELF_SIZE, 0.1), ("campus", CAMPUS_SIZE, 3.0)])
def test_voxelpose_calibration_reprojects_the_2d_annotations(data_dir, dataset, size, tolerance_px):
    """actorsGT.mat holds each actor's 3D joints and their 2D positions in every camera."""
    folder = data_dir / f"{dataset}_mmpose_subset"
    cams = read_voxelpose_calibration(folder / f"calibration_{dataset}.json", image_size=size)
    assert len(cams) == {"shelf": 5, "campus": 3}[dataset]
    samples = actors_gt(folder / "actorsGT.mat")
    assert samples
    errors = [np.linalg.norm(cam.project(X) - views[i], axis=1)
              for _, _, X, views in samples for i, cam in enumerate(cams.values()) if views[i].size]
    errors = np.concatenate(errors)
    assert errors.max() < tolerance_px, errors.max()


def test_4da_and_voxelpose_shelf_calibrations_agree(data_dir):
    """Same Shelf cameras: 4DA stores world->camera (R, t) in metres, VoxelPose R and the centre in mm."""
    four_da = read_4da_calibration(data_dir / "shelf_4da" / "shelf" / "calibration.json")
    voxel = read_voxelpose_calibration(data_dir / "shelf_mmpose_subset" / "calibration_shelf.json", SHELF_SIZE)
    gt = np.load(data_dir / "shelf_4da" / "shelf_gt_frames300_600_mm.npz")["gt"].reshape(-1, 3) / 1000.0
    gt = gt[np.isfinite(gt).all(axis=1)]
    assert list(four_da) == list(voxel) == ["0", "1", "2", "3", "4"]
    for name, cam in four_da.items():
        assert (cam.width, cam.height) == SHELF_SIZE
        visible = cam.visible(gt)
        assert visible.mean() > 0.9
        diff = np.linalg.norm(cam.project(gt[visible]) - voxel[name].project(gt[visible]), axis=1)
        assert diff.max() < 0.5, (name, diff.max())  # both files round the same calibration
        np.testing.assert_allclose(cam.center, voxel[name].center, atol=1e-3)


def test_fastervoxelpose_demo_is_panoptic_in_z_up_millimetres(data_dir):
    """The Faster VoxelPose demo calibration is the Panoptic HD calibration of five cameras, moved to
    Z-up and millimetres: reading both must give the same cameras."""
    demo = read_voxelpose_calibration(data_dir / "fastervoxelpose_demo" / "calibration.json", PANOPTIC_HD_SIZE)
    panoptic = read_panoptic_calibration(
        data_dir / "panoptic_mmpose" / "160906_band1" / "calibration_160906_band1.json", z_up=True)
    for i, name in enumerate(FASTERVOXELPOSE_DEMO_CAMERAS):
        a, b = demo[str(i)], panoptic[name]
        np.testing.assert_allclose(a.K, b.K, atol=1e-9)
        np.testing.assert_allclose(a.dist, b.dist, atol=1e-12)
        np.testing.assert_allclose(a.R, b.R, atol=1e-9)
        np.testing.assert_allclose(a.t, b.t, atol=1e-6)


@pytest.fixture(scope="module")
def band1(data_dir):
    folder = data_dir / "panoptic_mmpose" / "160906_band1"
    cams = read_panoptic_calibration(folder / "calibration_160906_band1.json")
    joints = []
    for path in sorted(glob.glob(str(folder / "hdPose3d_stage1_coco19" / "body3DScene_*.json"))):
        for body in json.loads(open(path).read())["bodies"]:
            j = np.asarray(body["joints19"], dtype=np.float64).reshape(19, 4)
            joints.append(j[j[:, 3] > 0.1, :3] / 100.0)  # cm -> m, confident joints
    return cams, np.concatenate(joints)


def test_panoptic_gt_projects_inside_hd_images(band1):
    cams, X = band1
    assert len(cams) == 31 and all((c.width, c.height) == PANOPTIC_HD_SIZE for c in cams.values())
    assert len(X) > 500
    visible = np.array([cam.visible(X) for cam in cams.values()])  # (cameras, joints)
    assert visible.mean(axis=1).min() > 0.6  # every HD camera sees most of the band
    assert (visible.sum(axis=0) >= 10).all()  # every joint is seen by many cameras
    for name in FASTERVOXELPOSE_DEMO_CAMERAS:
        assert visible[list(cams).index(name)].mean() > 0.85


def test_panoptic_rays_through_projections_meet_at_the_gt(band1):
    """Undistorting real (k1 ~ -0.28) projections and intersecting the rays of all cameras recovers X."""
    cams, X = band1
    X = X[::10]
    A = np.zeros((len(X), 3, 3))
    b = np.zeros((len(X), 3))
    for cam in cams.values():
        seen = cam.visible(X)
        o, d = cam.rays(cam.project(X[seen]))
        P = np.eye(3) - d[:, :, None] * d[:, None, :]  # projector orthogonal to each ray
        A[seen] += P
        b[seen] += (P @ o[:, :, None])[:, :, 0]
    np.testing.assert_allclose(np.linalg.solve(A, b[:, :, None])[:, :, 0], X, atol=1e-6)


def test_panoptic_z_up_puts_people_above_the_floor(band1, data_dir):
    _, X = band1
    up = X @ PANOPTIC_TO_Z_UP[:3, :3].T
    assert np.percentile(up[:, 2], 1) > -0.1 and up[:, 2].max() < 2.0  # Panoptic's floor is y = 0
    cams = read_panoptic_calibration(data_dir / "panoptic_mmpose" / "demo_images" / "camera_parameters.json",
                                     z_up=True)
    heights = np.array([c.center[2] for c in cams.values()])
    assert len(cams) == 31 and heights.min() > 0.0 and heights.max() < 5.0  # HD cameras ring the dome


def test_torch_pixel_rays_converge_at_real_image_corners(band1):
    """10 fixed-point steps (the default) undistort even the corners of Panoptic's strong barrel lenses."""
    import torch

    from avatarpose_core.cameras.torch_ops import camera_tensors

    cams, _ = band1
    corners = np.array([[0.0, 0.0], [1919.0, 0.0], [0.0, 1079.0], [1919.0, 1079.0], [959.5, 539.5]])
    stacked = camera_tensors(cams, dtype=torch.float64)
    origins, dirs = stacked.rays(torch.from_numpy(corners).expand(len(cams), -1, -1))
    points = (origins + 2.0 * dirs).numpy()
    for i, cam in enumerate(cams.values()):
        assert np.abs(cam.project(points[i]) - corners).max() < 1e-3, cam.name


def test_points_beyond_the_distortion_fold_are_not_visible(band1):
    """Panoptic's k1..k3 fold back at ~62 degrees off axis: a point there projects inside the image,
    yet lies far outside the field of view."""
    cams, _ = band1
    cam = cams["00_03"]
    angle = np.radians(63.0)
    X = cam.R.T @ (np.array([np.sin(angle), 0.0, np.cos(angle)]) - cam.t)
    assert cam.in_image(cam.project(X[None]))[0]
    assert not cam.visible(X[None])[0]
    angle = np.radians(25.0)
    X = cam.R.T @ (np.array([np.sin(angle), 0.0, np.cos(angle)]) - cam.t)
    assert cam.visible(X[None])[0]
