"""Read and check SMPL-format body model files (.npz, or chumpy .pkl through the restricted unpickler)."""
from __future__ import annotations

import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import scipy.sparse

from .errors import BodyModelError
from .safe_pickle import load_smpl_pickle

OPEN_MODEL_PATH = Path(__file__).with_name("data") / "open_smpl.npz"
NUM_JOINTS = 24
REGRESSOR_PREFIX = "regressor_"


def _dense(value: Any) -> np.ndarray:
    if scipy.sparse.issparse(value):
        return value.toarray()
    return np.asarray(value)


def read_model_arrays(path: str | Path) -> dict[str, Any]:
    """The arrays of an SMPL-format model file, densified and checked.

    Returns a dict with float64 `v_template (V,3)`, `shapedirs (V,3,K)`, `posedirs (V,3,P)`,
    `J_regressor (24,V)`, `weights (V,24)`, int64 `kintree_table (2,24)`, `f (F,3)`, any
    `regressor_<set> (J,V)`, and `model_id` (str).

    Raises:
        BodyModelError: unreadable file, unsupported extension, missing key or inconsistent shapes.
    """
    path = Path(path)
    if not path.is_file():
        raise BodyModelError(f"{path}: body model file not found")
    suffix = path.suffix.lower()
    if suffix == ".npz":
        try:
            with np.load(path, allow_pickle=False) as npz:
                raw = {k: npz[k] for k in npz.files}
        except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
            raise BodyModelError(f"{path}: cannot read body model .npz (object arrays refused): "
                                 f"{type(exc).__name__}: {exc}") from None
    elif suffix == ".pkl":
        raw = load_smpl_pickle(path)
    else:
        raise BodyModelError(f"{path}: unsupported body model file type {suffix!r}; expected .npz or .pkl")

    if "f" not in raw and "faces" in raw:
        raw["f"] = raw["faces"]
    missing = [k for k in ("v_template", "shapedirs", "posedirs", "J_regressor", "weights", "kintree_table", "f")
               if k not in raw]
    if missing:
        raise BodyModelError(f"{path}: body model file lacks {missing}; found keys {sorted(raw)}")
    try:
        arrays: dict[str, Any] = {
            "v_template": _dense(raw["v_template"]).astype(np.float64),
            "shapedirs": _dense(raw["shapedirs"]).astype(np.float64),
            "posedirs": _dense(raw["posedirs"]).astype(np.float64),
            "J_regressor": _dense(raw["J_regressor"]).astype(np.float64),
            "weights": _dense(raw["weights"]).astype(np.float64),
            "kintree_table": _dense(raw["kintree_table"]).astype(np.int64),
            "f": _dense(raw["f"]).astype(np.int64),
        }
        for key, value in raw.items():
            if key.startswith(REGRESSOR_PREFIX):
                arrays[key] = _dense(value).astype(np.float64)
    except (TypeError, ValueError) as exc:
        raise BodyModelError(f"{path}: body model arrays are not numeric: {exc}") from None
    model_id = raw.get("model_id")
    arrays["model_id"] = str(np.asarray(model_id).item()) if model_id is not None else "smpl"
    if "vertex_ids" in raw and "vertex_id_names" in raw:
        arrays["vertex_ids"] = dict(zip((str(n) for n in np.asarray(raw["vertex_id_names"])),
                                        (int(i) for i in np.asarray(raw["vertex_ids"]))))
    _check_shapes(path, arrays)
    _check_finite(path, arrays)
    return arrays


def read_regressor_file(path: str | Path, num_vertices: int) -> dict[str, np.ndarray]:
    """User keypoint regressors: an .npz of `regressor_<set>` (or `<set>`) arrays (J, V) over the mesh."""
    from .joint_sets import JOINT_SETS

    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as npz:
            raw = {k: npz[k] for k in npz.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise BodyModelError(f"{path}: cannot read keypoint regressor .npz: {type(exc).__name__}: {exc}") from None
    out = {}
    for key, value in raw.items():
        name = key[len(REGRESSOR_PREFIX):] if key.startswith(REGRESSOR_PREFIX) else key
        if name not in JOINT_SETS:
            raise BodyModelError(f"{path}: unknown joint set {name!r} in regressor file")
        expected = (len(JOINT_SETS[name]), num_vertices)
        if value.shape != expected:
            raise BodyModelError(f"{path}: regressor {key!r} has shape {value.shape}, expected {expected}")
        if not np.issubdtype(value.dtype, np.number) or not np.isfinite(value).all():
            raise BodyModelError(f"{path}: regressor {key!r} must hold finite numbers, got dtype {value.dtype}"
                                 + (" with non-finite values" if np.issubdtype(value.dtype, np.number) else ""))
        out[name] = value.astype(np.float64)
    return out


def _check_finite(path: Path, a: dict[str, Any]) -> None:
    """NaN or inf in a model array would turn every mesh and joint it touches into NaN, silently."""
    for key, value in a.items():
        if isinstance(value, np.ndarray) and value.dtype.kind == "f" and not np.isfinite(value).all():
            raise BodyModelError(f"{path}: {key} has {int((~np.isfinite(value)).sum())} non-finite values")


def _check_shapes(path: Path, a: dict[str, Any]) -> None:
    num_vertices = a["v_template"].shape[0]

    def expect(key: str, ok: bool, what: str) -> None:
        if not ok:
            raise BodyModelError(f"{path}: {key} has shape {a[key].shape}, expected {what}")

    expect("v_template", a["v_template"].shape == (num_vertices, 3), "(V, 3)")
    expect("shapedirs", a["shapedirs"].ndim == 3 and a["shapedirs"].shape[:2] == (num_vertices, 3), "(V, 3, K)")
    expect("posedirs", a["posedirs"].ndim == 3 and a["posedirs"].shape[:2] == (num_vertices, 3), "(V, 3, P)")
    expect("J_regressor", a["J_regressor"].shape == (NUM_JOINTS, num_vertices), f"({NUM_JOINTS}, {num_vertices})")
    expect("weights", a["weights"].shape == (num_vertices, NUM_JOINTS), f"({num_vertices}, {NUM_JOINTS})")
    expect("kintree_table", a["kintree_table"].shape == (2, NUM_JOINTS), f"(2, {NUM_JOINTS})")
    expect("f", a["f"].ndim == 2 and a["f"].shape[1] == 3, "(F, 3)")
    if a["f"].min() < 0 or a["f"].max() >= num_vertices:
        raise BodyModelError(f"{path}: faces index vertices outside [0, {num_vertices})")
    if a["shapedirs"].shape[2] < 1:
        raise BodyModelError(f"{path}: shapedirs has no shape components")
    parents = a["kintree_table"][0, 1:]
    if (parents < 0).any() or (parents >= np.arange(1, NUM_JOINTS)).any():
        raise BodyModelError(f"{path}: kintree_table parents must precede their children")
    for key in [k for k in a if k.startswith(REGRESSOR_PREFIX)]:
        expect(key, a[key].ndim == 2 and a[key].shape[1] == num_vertices, "(J, V)")
