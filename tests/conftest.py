"""Fixtures shared across test packages."""
from __future__ import annotations

import numpy as np
import pytest

from avatarpose_core.body.model_file import OPEN_MODEL_PATH

SMPL_V = 6890


@pytest.fixture(scope="session")
def smpl_like_arrays():
    """SMPL keys and dtypes, 6,890 vertices (the open mesh cut down), with pose correctives, no regressors."""
    with np.load(OPEN_MODEL_PATH) as npz:
        a = {k: npz[k] for k in npz.files}
    keep = np.all(a["f"] < SMPL_V, axis=1)
    J = a["J_regressor"][:, :SMPL_V].astype(np.float64)
    rng = np.random.default_rng(0)
    return {
        "v_template": a["v_template"][:SMPL_V].astype(np.float64),
        "shapedirs": a["shapedirs"][:SMPL_V].astype(np.float64),
        "posedirs": 1e-3 * rng.standard_normal((SMPL_V, 3, 207)),
        "J_regressor": J / J.sum(1, keepdims=True),
        "weights": a["weights"][:SMPL_V].astype(np.float64),
        "kintree_table": np.stack([np.r_[2**32 - 1, a["kintree_table"].astype(np.int64)[0, 1:]], np.arange(24)]).astype(np.uint32),
        "f": a["f"][keep].astype(np.uint32),
    }
