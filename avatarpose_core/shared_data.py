"""Where the real third-party data (Shelf, CMU motion capture, ...) lies for benchmarks and calibration
scripts: `../shared/data` beside a source checkout, and `read_arrays` for its .npz files. The product
itself never needs it.

`np.load` of a damaged or foreign file fails deep inside numpy (or, with pickles allowed, runs code);
`read_arrays` refuses pickles and names the file, the key or the value at fault.
"""
from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np

SHARED_DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"


class SharedDataError(ValueError):
    """A shared data file is missing, unreadable or lacks what its user needs; names the file."""


def read_arrays(path: str | Path, keys: tuple[str, ...], *, finite: tuple[str, ...] = ()) -> dict[str, np.ndarray]:
    """The arrays `keys` of an .npz file; those in `finite` must hold finite numbers (others may hold NaN).

    Raises:
        SharedDataError: missing file, not an .npz of plain arrays, a key missing, non-numeric or NaN values.
    """
    path = Path(path)
    if not path.is_file():
        raise SharedDataError(f"{path}: data file not found")
    try:
        with np.load(path, allow_pickle=False) as npz:
            if missing := [k for k in keys if k not in npz.files]:
                raise SharedDataError(f"{path}: lacks {', '.join(missing)}; it has {', '.join(npz.files) or 'nothing'}")
            arrays = {k: npz[k] for k in keys}
    except SharedDataError:
        raise
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise SharedDataError(f"{path}: not an .npz of plain arrays: {type(exc).__name__}: {exc}") from None
    for key, value in arrays.items():
        if not np.issubdtype(value.dtype, np.number):
            raise SharedDataError(f"{path}: {key} holds {value.dtype}, not numbers")
        if key in finite and not np.isfinite(value).all():
            raise SharedDataError(f"{path}: {key} has non-finite values")
    return arrays
