"""Read real SMPL `.pkl` files (chumpy pickles written by Python 2) without chumpy and without trusting them.

A pickle can run any callable it names, so a plain `pickle.load` of a downloaded file is code execution.
This unpickler resolves only the few globals that SMPL files contain (numpy arrays, dtypes and scalars,
scipy CSC matrices, chumpy `Ch` arrays) and refuses every other one, naming the file and the class,
before anything is called. chumpy objects and sparse matrices are rebuilt from their pickled state only,
as plain numpy / scipy objects, so no foreign `__setstate__` ever runs.
"""
from __future__ import annotations

import _codecs
import io
import pickle
from pathlib import Path
from typing import Any

import numpy as np
import scipy.sparse

from .errors import BodyModelError


class _PickledState:
    """Inert stand-in for an allowed class: it only records the state the pickle gives it."""

    kind = ""
    state: Any = None  # NEWOBJ skips __init__, so the default lives on the class

    def __init__(self, *args: Any) -> None:
        self.args = args

    def __setstate__(self, state: Any) -> None:
        self.state = state


class _ChumpyState(_PickledState):
    kind = "chumpy.ch.Ch"


class _CscState(_PickledState):
    kind = "scipy.sparse.csc_matrix"


def _reconstructor(cls: type, base: type, state: Any) -> Any:
    """Python 2's `copy_reg._reconstructor`, for the stand-in classes only (both resolved by find_class)."""
    if not (isinstance(cls, type) and issubclass(cls, _PickledState)) or base is not object:
        raise pickle.UnpicklingError(f"copy_reg._reconstructor of {cls!r} is not allowed")
    return cls(state) if state is not None else cls()


_NUMPY_MODULES = ("numpy.core.multiarray", "numpy._core.multiarray", "numpy")
_ALLOWED: dict[tuple[str, str], Any] = {
    **{(m, "_reconstruct"): np._core.multiarray._reconstruct for m in _NUMPY_MODULES},
    **{(m, "scalar"): np._core.multiarray.scalar for m in _NUMPY_MODULES},
    ("numpy", "ndarray"): np.ndarray,
    ("numpy", "dtype"): np.dtype,
    ("chumpy.ch", "Ch"): _ChumpyState,
    ("scipy.sparse.csc", "csc_matrix"): _CscState,
    ("scipy.sparse._csc", "csc_matrix"): _CscState,
    ("copy_reg", "_reconstructor"): _reconstructor,
    ("copyreg", "_reconstructor"): _reconstructor,
    ("__builtin__", "object"): object,
    ("builtins", "object"): object,
    **{(m, "set"): set for m in ("__builtin__", "builtins")},  # chumpy's _dirty_vars
    **{(m, "frozenset"): frozenset for m in ("__builtin__", "builtins")},
    ("_codecs", "encode"): _codecs.encode,  # how Python 3 writes bytes at protocol 2
}


class _RestrictedUnpickler(pickle.Unpickler):
    def __init__(self, file: io.BufferedIOBase, path: Path) -> None:
        super().__init__(file, encoding="latin1")
        self._path = path

    def find_class(self, module: str, name: str) -> Any:
        try:
            return _ALLOWED[(module, name)]
        except KeyError:
            raise BodyModelError(
                f"{self._path}: refusing to unpickle class {module}.{name}; an SMPL model file holds only "
                "numpy arrays, scipy CSC matrices and chumpy arrays"
            ) from None

    def persistent_load(self, pid: Any) -> Any:
        raise BodyModelError(f"{self._path}: refusing a pickle persistent id {pid!r}")


def _to_plain(obj: Any, path: Path, key: str) -> Any:
    """Turn a stand-in into the numpy / scipy object it describes."""
    if isinstance(obj, _ChumpyState):
        state = obj.state if isinstance(obj.state, dict) else {}
        if "x" not in state:
            raise BodyModelError(f"{path}: chumpy object under {key!r} has no array 'x'")
        return np.asarray(state["x"])
    if isinstance(obj, _CscState):
        state = obj.state if isinstance(obj.state, dict) else {}
        try:
            shape = tuple(int(s) for s in state.get("_shape", state.get("shape")))
            return scipy.sparse.csc_matrix(
                (np.asarray(state["data"]), np.asarray(state["indices"]), np.asarray(state["indptr"])),
                shape=shape,
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise BodyModelError(f"{path}: malformed sparse matrix under {key!r}: {exc}") from None
    if isinstance(obj, dict):
        return {k: _to_plain(v, path, f"{key}.{k}") for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return type(obj)(_to_plain(v, path, key) for v in obj)
    return obj


def load_smpl_pickle(path: str | Path) -> dict[str, Any]:
    """Load an SMPL-family `.pkl` into a dict of plain numpy arrays / scipy matrices / builtins.

    Raises:
        BodyModelError: the file is missing, not a pickle, not a dict, or names any class outside the
            allow-list (nothing the pickle names is called in that case).
    """
    path = Path(path)
    try:
        with open(path, "rb") as f:
            data = _RestrictedUnpickler(f, path).load()
    except BodyModelError:
        raise
    except OSError as exc:
        raise BodyModelError(f"{path}: cannot read body model file: {exc}") from None
    except Exception as exc:  # any malformed stream: UnpicklingError, EOFError, ValueError...
        raise BodyModelError(f"{path}: not a readable SMPL pickle: {type(exc).__name__}: {exc}") from None
    if not isinstance(data, dict):
        raise BodyModelError(f"{path}: an SMPL pickle holds a dict, found {type(data).__name__}")
    return {str(k): _to_plain(v, path, str(k)) for k, v in data.items()}

