"""The fused C++ (OpenMP) hash-grid kernels for CPU tensors, built once per machine at first use.

``csrc/hashgrid_cpu.cpp`` has a plain C ABI and includes no torch headers, so it is compiled directly
(``$CXX``, else ``c++``, with ``-O3 -march=native -fopenmp``) and called through ctypes, which releases
the GIL. Not ``torch.utils.cpp_extension.load``: that needs ninja, which a fresh machine lacks, and none
of its torch flags or headers apply to this source. The library goes to ``$TORCH_EXTENSIONS_DIR``
(default ``~/.cache/avatarpose/torch_extensions``) under a name keyed by the source, flags, compiler,
CPU instruction set and torch version (``-march=native`` code must not run on another CPU); it is written
to a temporary file and renamed, so concurrent first uses (pytest workers) cannot see half a library.
If it cannot be built, a warning is logged once and the ``auto`` backend uses the torch backend.
"""
from __future__ import annotations

import ctypes
import functools
import hashlib
import logging
import os
import platform
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import torch

from .errors import AvatarError
from .hash_kernels import GridLayout

logger = logging.getLogger(__name__)

SOURCE = Path(__file__).resolve().parent / "csrc" / "hashgrid_cpu.cpp"
CFLAGS = ("-O3", "-march=native", "-fopenmp", "-shared", "-fPIC", "-std=c++17")
_DTYPE_CODES = {torch.float32: 0, torch.float64: 1}
_P, _I64, _INT = ctypes.c_void_p, ctypes.c_int64, ctypes.c_int


def _compiler() -> str:
    compiler = os.environ.get("CXX") or shutil.which("c++") or shutil.which("g++")
    if not compiler:
        raise FileNotFoundError("no C++ compiler ($CXX, c++ or g++) on PATH")
    return compiler


def library_path(compiler: str) -> Path:
    """Where the kernels built by ``compiler`` for this machine live (the name keys everything they depend on)."""
    root = Path(os.environ.get("TORCH_EXTENSIONS_DIR") or Path.home() / ".cache" / "avatarpose" / "torch_extensions")
    cpu_flags = ""
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            cpu_flags = next((line for line in f if line.startswith(("flags", "Features"))), "")
    except OSError:
        pass
    version = subprocess.run([compiler, "--version"], capture_output=True, text=True, check=True).stdout
    key = hashlib.sha1(b"|".join([SOURCE.read_bytes(), " ".join(CFLAGS).encode(), version.encode(),
                                  platform.machine().encode(), cpu_flags.encode(), torch.__version__.encode()]))
    return root / "avatarpose_hashgrid" / f"hashgrid_cpu_{key.hexdigest()[:16]}.so"


def _build(compiler: str, path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".so.tmp")
    os.close(fd)
    try:
        done = subprocess.run([compiler, *CFLAGS, str(SOURCE), "-o", tmp], capture_output=True, text=True)
        if done.returncode != 0:
            raise OSError(f"{compiler} failed on {SOURCE}: {done.stderr.strip()[-2000:]}")
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


@functools.lru_cache(maxsize=1)
def load_library() -> ctypes.CDLL | None:
    """Build (first use on this machine) and load the kernels; None, with a warning, if that fails."""
    start = time.perf_counter()
    try:
        compiler = _compiler()
        path = library_path(compiler)
        built = not path.exists()
        if built:
            logger.info("building the hash-grid C++ kernels (once per machine) into %s", path)
            _build(compiler, path)
        lib = ctypes.CDLL(str(path))
    except (OSError, subprocess.SubprocessError) as exc:
        logger.warning("hash-grid C++ kernels unavailable (%s); falling back to the torch backend", exc)
        return None
    lib.avatarpose_hashgrid_forward.argtypes = [_INT, _P, _P, _P, _I64, _I64, _P, _P, _P, _I64, _I64, _INT]
    lib.avatarpose_hashgrid_backward.argtypes = [_INT, _P, _P, _P, _P, _P, _I64, _I64, _I64, _P, _P, _P, _I64, _I64, _INT]
    lib.avatarpose_hashgrid_forward.restype = _INT
    lib.avatarpose_hashgrid_backward.restype = _INT
    logger.info("hash-grid C++ kernels %s in %.1f s (%s)", "built" if built else "loaded", time.perf_counter() - start, path)
    return lib


def cpp_extension_available() -> bool:
    """Whether the C++ kernels can run here (builds them on first call)."""
    return load_library() is not None


@functools.lru_cache(maxsize=32)
def _layout_arrays(layout: GridLayout) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Per-level resolutions, row offsets and hashed flags as CPU arrays for the C ABI (kept alive here)."""
    return (
        torch.tensor(layout.resolutions, dtype=torch.int64),
        torch.tensor(layout.offsets[:-1], dtype=torch.int64),
        torch.tensor(layout.hashed, dtype=torch.uint8),
    )


def _ptr(t: torch.Tensor | None) -> int | None:
    return None if t is None else t.data_ptr()


class _CppHashGrid(torch.autograd.Function):
    @staticmethod
    def forward(ctx, x: torch.Tensor, table: torch.Tensor, layout: GridLayout) -> torch.Tensor:
        lib = load_library()
        x, table = x.contiguous(), table.contiguous()
        res, offsets, hashed = _layout_arrays(layout)
        out = torch.empty(x.shape[0], layout.levels * layout.features, dtype=table.dtype)
        if x.shape[0] > 0:
            rc = lib.avatarpose_hashgrid_forward(
                _DTYPE_CODES[table.dtype], _ptr(x), _ptr(table), _ptr(out), x.shape[0], layout.features,
                _ptr(res), _ptr(offsets), _ptr(hashed), layout.levels, layout.hashmap_size, torch.get_num_threads(),
            )
            assert rc == 0, f"hash-grid forward kernel returned {rc}"
        ctx.save_for_backward(x, table)
        ctx.layout = layout
        return out

    @staticmethod
    @torch.autograd.function.once_differentiable
    def backward(ctx, grad_out: torch.Tensor):
        lib = load_library()
        x, table = ctx.saved_tensors
        layout: GridLayout = ctx.layout
        grad_out = grad_out.contiguous().to(table.dtype)
        grad_x = torch.empty_like(x) if ctx.needs_input_grad[0] else None
        grad_table = torch.zeros_like(table) if ctx.needs_input_grad[1] else None
        if x.shape[0] > 0 and (grad_x is not None or grad_table is not None):
            res, offsets, hashed = _layout_arrays(layout)
            rc = lib.avatarpose_hashgrid_backward(
                _DTYPE_CODES[table.dtype], _ptr(x), _ptr(table), _ptr(grad_out), _ptr(grad_table), _ptr(grad_x),
                x.shape[0], layout.features, layout.rows, _ptr(res), _ptr(offsets), _ptr(hashed), layout.levels,
                layout.hashmap_size, torch.get_num_threads(),
            )
            assert rc == 0, f"hash-grid backward kernel returned {rc}"
        return grad_x, grad_table, None


def encode_cpp(x: torch.Tensor, table: torch.Tensor, layout: GridLayout) -> torch.Tensor:
    """Fused C++ encoding of CPU float32/float64 tensors; same contract as ``encode_naive``.

    Args:
        x: (N, 3) CPU points, clamped to [0, 1]^3 (zero gradient outside); same dtype as ``table``.
        table: (rows, F) CPU features.
    Returns:
        (N, L * F) features.
    Raises:
        AvatarError: on non-CPU tensors, an unsupported dtype, or when the kernels could not be built.
    """
    if x.device.type != "cpu" or table.device.type != "cpu":
        raise AvatarError(f"hash-grid cpp backend takes CPU tensors, got {x.device} and {table.device}")
    if table.dtype not in _DTYPE_CODES or x.dtype != table.dtype:
        raise AvatarError(f"hash-grid cpp backend takes float32 or float64 points and table of one dtype, "
                         f"got {x.dtype} and {table.dtype}")
    if load_library() is None:
        raise AvatarError("hash-grid cpp backend: the C++ kernels could not be built (see the warning above)")
    return _CppHashGrid.apply(x, table, layout)
