"""SMPL fits to 3D joints and to 2D keypoints, on people generated with the body model itself."""
import numpy as np
import torch

from avatarpose_core.body import load_body_model
from avatarpose_core.init.fit2d import fit_smpl_to_2d
from avatarpose_core.init.keypoint_skinning import KeypointSkinner
from avatarpose_core.init.smpl_fit import SMPLFitConfig, fit_smpl_to_joints, kabsch

from .rig import observe, ring, smpl_people



def test_keypoint_skinner_matches_mesh_regression(model):
    g = torch.Generator().manual_seed(3)
    x = [torch.randn(4, 10, generator=g), torch.randn(4, 3, generator=g), 0.4 * torch.randn(4, 69, generator=g),
         torch.randn(4, 3, generator=g)]
    out = model(*x)
    for joint_set in ("body25", "coco17"):
        ref = model.keypoints(out.vertices, out.joints, joint_set)
        assert torch.allclose(KeypointSkinner(model, joint_set)(*x), ref, atol=1e-5)


def test_kabsch_recovers_rotation():
    rng = np.random.default_rng(0)
    src = rng.normal(size=(2, 6, 3))
    from scipy.spatial.transform import Rotation
    R = Rotation.from_rotvec([[0.3, -1.0, 2.0], [0, 0, 0.5]]).as_matrix()
    dst = np.einsum("bij,bnj->bni", R, src) + [[[1, 2, 3]], [[0, 0, 0]]]
    Rf, tf = kabsch(src, dst, np.ones((2, 6)))
    np.testing.assert_allclose(Rf, R, atol=1e-9)
    np.testing.assert_allclose(tf, [[1, 2, 3], [0, 0, 0]], atol=1e-9)


def test_fit_to_noisy_joints_with_missing(model):
    betas, kp = smpl_people(model)
    rng = np.random.default_rng(0)
    noisy = kp + rng.normal(scale=0.01, size=kp.shape)
    w = np.ones(kp.shape[:3])
    noisy[0, 3, 4] = np.nan                              # a missing wrist
    w[1, :, 19:] = 0.0                                    # feet never seen for person 1
    fit = fit_smpl_to_joints(model, noisy, w, "body25")
    err = np.linalg.norm(fit.joints - kp, axis=-1)
    seen = (w > 0) & np.isfinite(noisy).all(-1)
    assert err[seen].mean() < 0.015, err[seen].mean()     # 1 cm noise per joint, smoothed
    assert err[1, :, 19:].mean() < 0.12                   # unseen toes/heels stay within a foot length
    assert fit.betas.shape == (2, 10) and fit.body_pose.shape == (2, 8, 69)
    assert np.isfinite(fit.error).all()
    # shapes fixed when known: betas returned unchanged
    fixed = fit_smpl_to_joints(model, noisy, w, "body25", SMPLFitConfig(fit_shape=False, pose_iterations=10),
                               betas=fit.betas)
    np.testing.assert_allclose(fixed.betas, fit.betas, atol=1e-6)


def test_fit_to_2d_improves_a_perturbed_start(model):
    _, kp = smpl_people(model, P=1, F=4, seed=1)
    cams = ring(4)
    kp2d = np.stack([np.stack([observe(c, kp[0, f]) for c in cams]) for f in range(4)])[None]   # (1,4,4,25,3)
    start = fit_smpl_to_joints(model, kp + 0.03, np.ones(kp.shape[:3]), "body25")               # 3 cm off
    err0 = np.linalg.norm(start.joints - kp, axis=-1).mean()
    fit = fit_smpl_to_2d(model, cams, kp2d, "body25", start)
    err1 = np.linalg.norm(fit.joints - kp, axis=-1).mean()
    assert err0 > 0.025 and err1 < 0.5 * err0, (err0, err1)


def test_fits_work_with_a_real_smpl_format_model(tmp_path, smpl_like_arrays):
    """A user's SMPL file (6,890 vertices, pose correctives) goes through both fits like the open model."""
    np.savez(tmp_path / "SMPL_NEUTRAL.npz", **smpl_like_arrays)
    smpl = load_body_model(tmp_path / "SMPL_NEUTRAL.npz")
    assert smpl.v_template.shape[0] == 6890
    _, people = smpl_people(smpl)
    rng = np.random.default_rng(0)
    fit = fit_smpl_to_joints(smpl, people + rng.normal(scale=0.01, size=people.shape), np.ones(people.shape[:3]),
                             "body25")
    assert np.linalg.norm(fit.joints - people, axis=-1).mean() < 0.02     # 1 cm noise per joint
    kp = people[:1, :4]
    cams = ring(4)
    kp2d = np.stack([np.stack([observe(c, kp[0, f]) for c in cams]) for f in range(4)])[None]
    start = fit_smpl_to_joints(smpl, kp + 0.03, np.ones(kp.shape[:3]), "body25")
    refined = fit_smpl_to_2d(smpl, cams, kp2d, "body25", start)
    assert np.linalg.norm(refined.joints - kp, axis=-1).mean() < 0.5 * np.linalg.norm(start.joints - kp, axis=-1).mean()
