"""Real-SMPL-format files (.npz and chumpy .pkl) load through the same path; hostile pickles are refused."""
from __future__ import annotations

import os
import pickle
import sys
import types

import numpy as np
import pytest
import scipy.sparse
import torch

from avatarpose_core.body import BodyModelError, load_body_model
from avatarpose_core.body.safe_pickle import load_smpl_pickle

SMPL_V = 6890  # vertices of a real SMPL mesh (the smpl_like_arrays fixture in tests/conftest.py)

def _write_chumpy_pickle(path, arrays, extra=None, protocol=2):
    """Write a pickle like SMPL's: chumpy `Ch` objects (a stand-in registered as chumpy.ch.Ch), a CSC matrix."""
    chumpy, chumpy_ch = types.ModuleType("chumpy"), types.ModuleType("chumpy.ch")

    class Ch:  # what chumpy pickles: an object whose state holds the array as 'x'
        def __init__(self, x):
            self.x = x
            self._dirty_vars = set()

    Ch.__module__, Ch.__qualname__ = "chumpy.ch", "Ch"
    chumpy_ch.Ch = Ch
    sys.modules.update({"chumpy": chumpy, "chumpy.ch": chumpy_ch})
    try:
        data = dict(arrays)
        data["v_template"] = Ch(arrays["v_template"])
        data["shapedirs"] = Ch(arrays["shapedirs"])
        data["J_regressor"] = scipy.sparse.csc_matrix(arrays["J_regressor"])
        data["bs_style"], data["bs_type"] = "lbs", "lrotmin"
        data.update(extra or {})
        with open(path, "wb") as f:
            pickle.dump(data, f, protocol=protocol)
    finally:
        del sys.modules["chumpy"], sys.modules["chumpy.ch"]


def _params(batch=2, seed=0):
    g = torch.Generator().manual_seed(seed)
    return (torch.randn(batch, 10, generator=g), 0.3 * torch.randn(batch, 3, generator=g),
            0.3 * torch.randn(batch, 69, generator=g), torch.randn(batch, 3, generator=g))


def test_real_smpl_npz_and_chumpy_pkl_load_the_same_model(tmp_path, smpl_like_arrays):
    np.savez(tmp_path / "SMPL_NEUTRAL.npz", **smpl_like_arrays)
    _write_chumpy_pickle(tmp_path / "SMPL_NEUTRAL.pkl", smpl_like_arrays)
    from_npz = load_body_model(tmp_path / "SMPL_NEUTRAL.npz")
    from_pkl = load_body_model(tmp_path / "SMPL_NEUTRAL.pkl")
    assert from_npz.model_id == from_pkl.model_id == "smpl"
    assert from_pkl.has_pose_correctives
    params = _params()
    a, b = from_npz(*params), from_pkl(*params)
    assert torch.equal(a.vertices, b.vertices) and torch.equal(a.joint_transforms, b.joint_transforms)
    ref = from_pkl.smpl(betas=params[0], global_orient=params[1], body_pose=params[2], transl=params[3])
    assert torch.allclose(b.vertices, ref.vertices, atol=1e-5)  # pose correctives applied as smplx does
    open_model = load_body_model()
    expected = open_model.rest_vertices(params[0])[:, :SMPL_V]
    assert torch.allclose(from_pkl.rest_vertices(params[0]), expected, atol=1e-6)


def test_protocol0_chumpy_pickle_reads_the_same_arrays(tmp_path):
    """Old pickles rebuild objects through copy_reg._reconstructor; only the stand-ins may be rebuilt."""
    rng = np.random.default_rng(1)
    arrays = {"v_template": rng.standard_normal((5, 3)), "shapedirs": rng.standard_normal((5, 3, 2)),
              "J_regressor": np.eye(5)[:3], "f": np.array([[0, 1, 2]], np.uint32)}
    _write_chumpy_pickle(tmp_path / "old.pkl", arrays, protocol=0)
    loaded = load_smpl_pickle(tmp_path / "old.pkl")
    for key, value in arrays.items():
        got = loaded[key].toarray() if scipy.sparse.issparse(loaded[key]) else loaded[key]
        assert np.array_equal(got, value), key
    assert loaded["bs_style"] == "lbs"


def test_real_smpl_keypoints_use_documented_vertex_ids(tmp_path, smpl_like_arrays):
    np.savez(tmp_path / "smpl.npz", **smpl_like_arrays)
    body = load_body_model(tmp_path / "smpl.npz")
    out = body(*_params(1))
    coco = body.keypoints(out.vertices, out.joints, "coco23")
    assert coco.shape == (1, 23, 3)
    assert torch.allclose(coco[0, 0], out.vertices[0, 332])  # nose: smplx vertex_ids['smplh']['nose']
    shelf = body.keypoints(out.vertices, out.joints, "shelf14")
    assert torch.allclose(shelf[0, 13], out.vertices[0, 411])  # Top-Head
    neck, head = body.keypoints(out.vertices, out.joints, "smpl24")[0, [12, 15]]
    assert torch.allclose(shelf[0, 12], (neck + head) / 2, atol=0.05)  # Bottom-Head: the upper neck


def test_user_regressor_file_overrides(tmp_path, smpl_like_arrays):
    np.savez(tmp_path / "smpl.npz", **smpl_like_arrays)
    regressor = np.zeros((14, SMPL_V))
    regressor[:, 7] = 1.0
    np.savez(tmp_path / "J_regressor_shelf.npz", regressor_shelf14=regressor)
    body = load_body_model(tmp_path / "smpl.npz", keypoint_regressors=tmp_path / "J_regressor_shelf.npz")
    out = body(*_params(1))
    assert torch.allclose(body.keypoints(out.vertices, out.joints, "shelf14")[0], out.vertices[0, 7].expand(14, 3))
    np.savez(tmp_path / "bad.npz", regressor_shelf14=regressor[:3])
    with pytest.raises(BodyModelError, match="bad.npz.*shape"):
        load_body_model(tmp_path / "smpl.npz", keypoint_regressors=tmp_path / "bad.npz")


class _Exploit:
    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


def test_malicious_pickle_is_refused_without_side_effect(tmp_path, smpl_like_arrays):
    marker = tmp_path / "pwned"
    path = tmp_path / "SMPL_MALE.pkl"
    _write_chumpy_pickle(path, smpl_like_arrays, extra={"posedirs": _Exploit(marker)})
    with pytest.raises(BodyModelError, match=r"SMPL_MALE\.pkl.*(posix|os)\.system"):
        load_body_model(path)
    assert not marker.exists()
    with open(path, "wb") as f:
        pickle.dump({"f": [eval]}, f, protocol=2)
    with pytest.raises(BodyModelError, match=r"builtin_*\.eval"):
        load_body_model(path)


def test_bad_files_name_the_file(tmp_path, smpl_like_arrays):
    with pytest.raises(BodyModelError, match="not found"):
        load_body_model(tmp_path / "missing.pkl")
    (tmp_path / "garbage.pkl").write_bytes(b"not a pickle at all")
    with pytest.raises(BodyModelError, match="garbage.pkl"):
        load_body_model(tmp_path / "garbage.pkl")
    (tmp_path / "model.obj").write_text("v 0 0 0\n")
    with pytest.raises(BodyModelError, match="unsupported"):
        load_body_model(tmp_path / "model.obj")
    partial = {k: v for k, v in smpl_like_arrays.items() if k != "weights"}
    np.savez(tmp_path / "partial.npz", **partial)
    with pytest.raises(BodyModelError, match=r"partial\.npz.*weights"):
        load_body_model(tmp_path / "partial.npz")
    np.savez(tmp_path / "objects.npz", v_template=np.array([object()], dtype=object))
    with pytest.raises(BodyModelError, match="objects.npz"):
        load_body_model(tmp_path / "objects.npz")
    wrong = dict(smpl_like_arrays, J_regressor=smpl_like_arrays["J_regressor"][:20])
    np.savez(tmp_path / "wrong.npz", **wrong)
    with pytest.raises(BodyModelError, match=r"wrong\.npz: J_regressor has shape"):
        load_body_model(tmp_path / "wrong.npz")
