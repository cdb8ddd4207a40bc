"""Multiresolution hash encoding (Instant-NGP) of canonical-space points, with swappable backends.

``HashGridEncoding(HashGridConfig(...))(x)`` maps (N, 3) points in [0, 1]^3 to (N, levels * features)
float32 features, differentiable w.r.t. the table and w.r.t. x (the deformer's pose gradients flow
through x). Points outside [0, 1]^3 are clamped to the unit cube: they read the boundary's features and
get zero gradient w.r.t. x (as ``torch.clamp``). Indexing conventions are in ``hash_kernels.py``.

Backends, numerically interchangeable (tests/core/avatar/test_encoding.py):
  - ``"naive"``: per-level, per-corner gathers with autograd; the reference, slow backward.
  - ``"torch"``: one vectorised gather and a hand-written backward (``index_add_``); runs on CUDA.
  - ``"cpp"``: fused OpenMP C++ kernels for CPU tensors, built once per machine at first use.
  - ``"auto"``: ``"cpp"`` for CPU tensors when the extension builds, else ``"torch"``.

Configurations: ``HashGridConfig.release()`` is Instant-NGP's (16 levels x 2, 2^19 rows, resolutions
16 .. 7006, 13.1 M parameters), for a GPU. ``HashGridConfig.cpu()`` (12 levels x 2, 2^16 rows,
per-level scale 1.37: resolutions 16 .. 510, 1.3 M parameters) is for training on 2 CPU cores, because
  - the cost per sample is proportional to the levels, and a 2^16-row level (512 KB) stays in a core's
    L2 cache while the kernels sweep a block of samples through it, where a 2^19-row level (4 MB) does
    not: forward + backward per sample measured 1.5-2.8x the release's (interleaved runs, 2 threads);
  - the optimiser's step is per parameter (Adam reads and writes 4 table-sized tensors): 10x fewer;
  - it gives up detail that CPU-sized views cannot show: at 256 x 192 a person spans ~150 px, about
    1.1 cm per pixel, and 510 cells over a ~1.9 m canonical cube are 3.7 mm. Finer levels on a 2^16
    table mostly collide: ~2 m^2 of body surface covers ~150 k vertices at 3.7 mm, ~1 M at 1.4 mm.
    On a body-surface colour field with 2 cm detail (``bench/hashgrid.py --fit-steps 400``, 8192
    points a step) the held-out PSNR was 20.5 dB for this configuration, 19.6 dB with Instant-NGP's
    scale 1.5 (finest 1383) and 18.4 dB with 8 levels x 2^15 rows.
"""
from __future__ import annotations

from dataclasses import dataclass

import torch

from .errors import AvatarError
from .hash_kernels import GridLayout, make_grid_layout
from .hash_kernels_cpp import cpp_extension_available, encode_cpp
from .hash_kernels_torch import encode_naive, encode_torch

BACKENDS = ("auto", "naive", "cpp", "torch")


@dataclass(frozen=True)
class HashGridConfig:
    """Sizes of a hash grid. Defaults are Instant-NGP's (``release()``); see ``cpu()`` for 2 cores.

    Attributes:
        levels: number of resolution levels L.
        features_per_level: features F stored per table row.
        log2_hashmap_size: rows of a hashed level, as a power of two.
        base_resolution: cells per axis of the coarsest level.
        per_level_scale: resolution growth factor between levels.
        init_scale: table entries start uniform in [-init_scale, init_scale] (Instant-NGP: 1e-4).
        backend: one of ``BACKENDS``.
    """

    levels: int = 16
    features_per_level: int = 2
    log2_hashmap_size: int = 19
    base_resolution: int = 16
    per_level_scale: float = 1.5
    init_scale: float = 1e-4
    backend: str = "auto"

    def __post_init__(self) -> None:
        if self.backend not in BACKENDS:
            raise AvatarError(f"HashGridConfig.backend must be one of {BACKENDS}, got {self.backend!r}")
        if not 1 <= self.levels <= 64:
            raise AvatarError(f"HashGridConfig.levels must be in [1, 64], got {self.levels}")
        if not 1 <= self.features_per_level <= 64:
            raise AvatarError(f"HashGridConfig.features_per_level must be in [1, 64], got {self.features_per_level}")
        if not 4 <= self.log2_hashmap_size <= 24:
            raise AvatarError(f"HashGridConfig.log2_hashmap_size must be in [4, 24], got {self.log2_hashmap_size}")
        if self.base_resolution < 1:
            raise AvatarError(f"HashGridConfig.base_resolution must be >= 1, got {self.base_resolution}")
        if not self.per_level_scale >= 1.0:
            raise AvatarError(f"HashGridConfig.per_level_scale must be >= 1, got {self.per_level_scale}")
        finest = self.base_resolution * self.per_level_scale ** (self.levels - 1)
        if finest > 2**20:
            raise AvatarError(f"HashGridConfig: finest resolution {finest:.0f} exceeds 2^20 cells per axis "
                              "(float32 positions lose the cell index)")
        if not self.init_scale >= 0.0:
            raise AvatarError(f"HashGridConfig.init_scale must be >= 0, got {self.init_scale}")

    @classmethod
    def release(cls, **overrides) -> HashGridConfig:
        """Instant-NGP's sizes: 16 levels x 2 features, 2^19 rows, resolutions 16 .. 16 * 1.5^15."""
        return cls(**overrides)

    @classmethod
    def cpu(cls, **overrides) -> HashGridConfig:
        """Sized for training on 2 CPU cores (why: module docstring): 12 levels x 2, 2^16 rows, finest 510."""
        return cls(**{"levels": 12, "log2_hashmap_size": 16, "per_level_scale": 1.37, **overrides})

    @property
    def output_dim(self) -> int:
        return self.levels * self.features_per_level


class HashGridEncoding(torch.nn.Module):
    """Trainable hash-grid features of points in the unit cube.

    The table is one ``(rows, features_per_level)`` parameter holding all levels (``self.layout`` says
    where each level starts). ``forward(x (..., 3)) -> (..., levels * features_per_level)``.
    """

    def __init__(self, config: HashGridConfig | None = None, *, generator: torch.Generator | None = None):
        super().__init__()
        self.config = config if config is not None else HashGridConfig()
        c = self.config
        self.layout: GridLayout = make_grid_layout(
            c.levels, c.features_per_level, c.log2_hashmap_size, c.base_resolution, c.per_level_scale
        )
        table = torch.empty(self.layout.rows, c.features_per_level, dtype=torch.float32)
        table.uniform_(-c.init_scale, c.init_scale, generator=generator)
        self.table = torch.nn.Parameter(table)

    @property
    def output_dim(self) -> int:
        return self.config.output_dim

    def backend_for(self, device: torch.device) -> str:
        """The backend that ``forward`` uses for points on ``device`` (resolves ``"auto"``)."""
        backend = self.config.backend
        if backend in ("naive", "torch"):
            return backend
        cpu_float = device.type == "cpu" and self.table.dtype in (torch.float32, torch.float64)
        if backend == "cpp":
            if not cpu_float:
                raise AvatarError(f"HashGridConfig.backend='cpp' runs on CPU float32/float64 tensors only, "
                                 f"got {self.table.dtype} on {device}")
            return "cpp"
        if cpu_float and cpp_extension_available():
            return "cpp"
        return "torch"  # off CPU, or the C++ build failed (the loader logged why)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Encode points.

        Args:
            x: (..., 3) points in [0, 1]^3 (clamped), on the table's device.
        Returns:
            (..., levels * features_per_level) features in the table's dtype.
        Raises:
            AvatarError: points not (..., 3), on another device than the table, or NaN.
        """
        if x.shape[-1:] != (3,):
            raise AvatarError(f"HashGridEncoding expects points of shape (..., 3), got {tuple(x.shape)}")
        if x.device != self.table.device:
            raise AvatarError(f"HashGridEncoding: points on {x.device}, table on {self.table.device}")
        flat = x.reshape(-1, 3).to(self.table.dtype)
        if torch.isnan(flat).any():
            raise AvatarError(f"HashGridEncoding: {int(torch.isnan(flat).any(dim=1).sum())} of {flat.shape[0]} "
                             "points are NaN")
        backend = self.backend_for(flat.device)
        if backend == "naive":
            out = encode_naive(flat, self.table, self.layout)
        elif backend == "torch":
            out = encode_torch(flat, self.table, self.layout)
        else:
            out = encode_cpp(flat, self.table, self.layout)
        return out.reshape(*x.shape[:-1], self.output_dim)

    def extra_repr(self) -> str:
        c = self.config
        return (
            f"levels={c.levels}, features={c.features_per_level}, log2_T={c.log2_hashmap_size}, "
            f"resolutions={self.layout.resolutions[0]}..{self.layout.resolutions[-1]}, "
            f"dense_levels={self.layout.hashed.count(False)}, backend={c.backend}"
        )
