"""Hash-grid encoding: layout, reference values, and every backend against the naive reference."""
from __future__ import annotations

import pytest
import torch

from avatarpose_core.avatar.encoding import HashGridConfig, HashGridEncoding
from avatarpose_core.avatar.errors import AvatarError
from avatarpose_core.avatar.hash_kernels import make_grid_layout
from avatarpose_core.avatar.hash_kernels_cpp import encode_cpp
from avatarpose_core.avatar.hash_kernels_torch import encode_naive, encode_torch

FAST_BACKENDS = ["torch", "cpp"]
ENCODERS = {"naive": encode_naive, "torch": encode_torch, "cpp": encode_cpp}


def _small_encoding(dtype=torch.float64, log2_t=10, levels=4, features=2) -> HashGridEncoding:
    """4 levels, resolutions 4, 6, 9, 13: two dense levels ((res+1)^3 <= 1024) and two hashed ones."""
    config = HashGridConfig(
        levels=levels, features_per_level=features, log2_hashmap_size=log2_t, base_resolution=4,
        per_level_scale=1.5, init_scale=1.0,
    )
    return HashGridEncoding(config, generator=torch.Generator().manual_seed(0)).to(dtype)


def _test_points(dtype=torch.float64) -> torch.Tensor:
    """Random points plus the awkward ones: corners and faces of the cube, cell boundaries, outside."""
    g = torch.Generator().manual_seed(1)
    random = torch.rand(200, 3, generator=g, dtype=dtype)
    boundaries = torch.tensor([k / 36 for k in range(37)], dtype=dtype)  # multiples of 1/res for res | 36
    on_cells = torch.stack([boundaries, boundaries.flip(0), torch.full_like(boundaries, 0.5)], dim=1)
    special = torch.tensor(
        [[0, 0, 0], [1, 1, 1], [1, 0, 1], [0.5, 1, 0], [-0.3, 0.5, 0.5], [1.7, -2.0, 0.25], [0.2, 0.3, 1.0001]],
        dtype=dtype,
    )
    return torch.cat([random, on_cells, special])


def test_release_layout_matches_instant_ngp():
    layout = make_grid_layout(16, 2, 19, 16, 1.5)
    assert layout.resolutions[:5] == (16, 24, 36, 54, 81)
    assert layout.resolutions[-1] == 7006
    # (res+1)^3 <= 2^19 up to res = 54 (55^3 = 166375); 82^3 > 2^19.
    assert layout.hashed == (False,) * 4 + (True,) * 12
    assert layout.level_rows(0) == 17**3 and layout.level_rows(4) == 2**19
    assert layout.rows == 17**3 + 25**3 + 37**3 + 55**3 + 12 * 2**19


def test_naive_matches_hand_computed_trilinear_and_hash():
    enc = _small_encoding()
    table, layout = enc.table.detach(), enc.layout
    x = torch.tensor([[0.3, 0.55, 0.9]], dtype=torch.float64)
    out = encode_naive(x, table, layout)
    for level, res in enumerate(layout.resolutions):
        pos = [v * res for v in x[0].tolist()]
        cell = [min(int(p // 1), res - 1) for p in pos]
        frac = [p - c for p, c in zip(pos, cell)]
        expected = torch.zeros(layout.features, dtype=torch.float64)
        for dx in (0, 1):
            for dy in (0, 1):
                for dz in (0, 1):
                    cx, cy, cz = cell[0] + dx, cell[1] + dy, cell[2] + dz
                    if layout.hashed[level]:
                        row = ((cx * 1) ^ (cy * 2654435761) ^ (cz * 805459861)) % 2**32 % layout.hashmap_size
                    else:
                        row = cx + (res + 1) * (cy + (res + 1) * cz)
                    w = (frac[0] if dx else 1 - frac[0]) * (frac[1] if dy else 1 - frac[1])
                    w *= frac[2] if dz else 1 - frac[2]
                    expected += w * table[layout.offsets[level] + row]
        f = layout.features
        torch.testing.assert_close(out[0, level * f : (level + 1) * f], expected, rtol=0, atol=1e-12)


def test_naive_is_continuous_across_cell_boundaries():
    enc = _small_encoding()
    eps = 1e-9
    x = torch.tensor([[0.5, 1 / 3, 0.25]], dtype=torch.float64)  # on cell boundaries of several levels
    shift = torch.tensor([[eps, eps, eps]], dtype=torch.float64)
    a = encode_naive(x - shift, enc.table.detach(), enc.layout)
    b = encode_naive(x + shift, enc.table.detach(), enc.layout)
    assert (a - b).abs().max() < 1e-6


@pytest.mark.parametrize("backend", FAST_BACKENDS)
@pytest.mark.parametrize("features", [1, 2, 4])
def test_fast_backend_matches_naive_values_and_gradients(backend, features):
    enc = _small_encoding(features=features)
    x = _test_points().requires_grad_(True)
    weights = torch.randn(x.shape[0], enc.output_dim, dtype=torch.float64, generator=torch.Generator().manual_seed(2))

    ref = encode_naive(x, enc.table, enc.layout)
    ref_gx, ref_gt = torch.autograd.grad((ref * weights).sum(), [x, enc.table])
    fast_enc = HashGridEncoding(HashGridConfig(**{**enc.config.__dict__, "backend": backend})).to(torch.float64)
    fast_enc.table.data.copy_(enc.table.data)
    out = fast_enc(x)
    gx, gt = torch.autograd.grad((out * weights).sum(), [x, fast_enc.table])

    torch.testing.assert_close(out, ref, rtol=0, atol=1e-12)
    torch.testing.assert_close(gt, ref_gt, rtol=0, atol=1e-12)
    torch.testing.assert_close(gx, ref_gx, rtol=1e-10, atol=1e-9)
    outside = ((x < 0) | (x > 1)).detach()
    assert outside.any() and (gx[outside] == 0).all()


@pytest.mark.parametrize("backend", ["naive"] + FAST_BACKENDS)
def test_gradients_match_finite_differences(backend):
    # Tiny grid (resolution 2 dense, 3 hashed into 32 rows) so the numerical Jacobian stays cheap.
    enc = _small_encoding(log2_t=5, levels=2)
    enc = HashGridEncoding(HashGridConfig(**{**enc.config.__dict__, "base_resolution": 2})).to(torch.float64)
    assert enc.layout.hashed == (False, True)
    encode = ENCODERS[backend]
    # Away from cell boundaries the encoding is smooth in x (trilinear), so finite differences apply.
    x = torch.rand(8, 3, generator=torch.Generator().manual_seed(3), dtype=torch.float64) * 0.9 + 0.05
    x.requires_grad_(True)
    assert torch.autograd.gradcheck(lambda p, t: encode(p, t, enc.layout), (x, enc.table))


@pytest.mark.parametrize("backend", ["naive"] + FAST_BACKENDS)
def test_points_outside_the_cube_read_the_clamped_point(backend):
    enc = HashGridEncoding(HashGridConfig(levels=3, log2_hashmap_size=8, base_resolution=4, backend=backend))
    x = torch.tensor([[-0.5, 0.3, 1.5], [2.0, 2.0, -1.0]])
    torch.testing.assert_close(enc(x), enc(x.clamp(0, 1)), rtol=0, atol=0)


@pytest.mark.parametrize("backend", ["naive"] + FAST_BACKENDS)
def test_empty_batch_and_leading_dims(backend):
    enc = HashGridEncoding(HashGridConfig(levels=3, log2_hashmap_size=8, base_resolution=4, backend=backend))
    empty = torch.zeros(0, 3, requires_grad=True)
    out = enc(empty)
    assert out.shape == (0, enc.output_dim) and out.dtype == torch.float32
    out.sum().backward()
    assert enc.table.grad is not None and (enc.table.grad == 0).all()
    assert enc(torch.rand(2, 5, 3)).shape == (2, 5, enc.output_dim)


def test_module_defaults_and_bad_input():
    enc = HashGridEncoding(HashGridConfig(), generator=torch.Generator().manual_seed(0))
    assert enc.output_dim == 32 and enc.table.dtype == torch.float32
    assert enc.table.abs().max() <= 1e-4 and enc.table.std() > 1e-5
    with pytest.raises(AvatarError, match=r"shape \(\.\.\., 3\)"):
        enc(torch.rand(4, 2))
    with pytest.raises(AvatarError, match="2 of 3 points are NaN"):
        enc(torch.tensor([[0.5, float("nan"), 0.5], [0.1, 0.2, 0.3], [float("nan")] * 3]))
    with pytest.raises(AvatarError, match="backend"):
        HashGridConfig(backend="triton")
    with pytest.raises(AvatarError, match="log2_hashmap_size"):
        HashGridConfig(log2_hashmap_size=25)
    with pytest.raises(AvatarError, match="finest resolution"):
        HashGridConfig(levels=40, per_level_scale=2.0)


def test_auto_backend_uses_the_torch_path_off_cpu():
    enc = HashGridEncoding(HashGridConfig(levels=2, log2_hashmap_size=8))
    assert enc.backend_for(torch.device("cuda")) == "torch"
    cpp = HashGridEncoding(HashGridConfig(levels=2, log2_hashmap_size=8, backend="cpp"))
    with pytest.raises(AvatarError, match="CPU float32/float64 tensors only"):
        cpp.backend_for(torch.device("cuda"))


def test_torch_backend_is_device_agnostic():
    # The meta device runs every op for shapes only: any op or tensor pinned to the CPU would fail here.
    enc = _small_encoding(dtype=torch.float32)
    table = enc.table.detach().to("meta").requires_grad_(True)
    x = torch.rand(100, 3).to("meta").requires_grad_(True)
    out = encode_torch(x, table, enc.layout)
    assert out.shape == (100, enc.output_dim) and out.device.type == "meta"
    gx, gt = torch.autograd.grad(out.sum(), [x, table])
    assert gx.shape == x.shape and gt.shape == table.shape and gt.device.type == "meta"


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA device on this machine")
def test_torch_backend_on_cuda_matches_cpu():
    enc = _small_encoding(dtype=torch.float32)
    x = _test_points(torch.float32)
    ref = encode_naive(x, enc.table.detach(), enc.layout)
    out = encode_torch(x.cuda(), enc.table.detach().cuda(), enc.layout)
    torch.testing.assert_close(out.cpu(), ref, rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("threads", [1, 3])
def test_cpp_backward_matches_naive_for_any_thread_count(threads):
    # 6000 points span several 2048-sample blocks, so threads > 1 accumulate into private buffers.
    enc = _small_encoding()
    x = torch.rand(6000, 3, generator=torch.Generator().manual_seed(4), dtype=torch.float64).requires_grad_(True)
    g = torch.randn(6000, enc.output_dim, generator=torch.Generator().manual_seed(5), dtype=torch.float64)
    ref = torch.autograd.grad((encode_naive(x, enc.table, enc.layout) * g).sum(), [x, enc.table])
    before = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        out = torch.autograd.grad((encode_cpp(x, enc.table, enc.layout) * g).sum(), [x, enc.table])
    finally:
        torch.set_num_threads(before)
    torch.testing.assert_close(out[1], ref[1], rtol=0, atol=1e-11)
    torch.testing.assert_close(out[0], ref[0], rtol=1e-10, atol=1e-9)


@pytest.mark.parametrize("backend", FAST_BACKENDS)
def test_fast_backend_matches_naive_in_float32(backend):
    enc = _small_encoding(dtype=torch.float32)
    x = _test_points(torch.float32).requires_grad_(True)
    g = torch.randn(x.shape[0], enc.output_dim, generator=torch.Generator().manual_seed(6))
    ref = encode_naive(x, enc.table, enc.layout)
    ref_grads = torch.autograd.grad((ref * g).sum(), [x, enc.table])
    out = ENCODERS[backend](x, enc.table, enc.layout)
    grads = torch.autograd.grad((out * g).sum(), [x, enc.table])
    torch.testing.assert_close(out, ref, rtol=0, atol=2e-6)
    torch.testing.assert_close(grads[1], ref_grads[1], rtol=0, atol=2e-6)
    torch.testing.assert_close(grads[0], ref_grads[0], rtol=1e-4, atol=1e-4)


def test_bench_times_every_backend_alike_and_the_kernels_beat_naive(monkeypatch):
    from avatarpose_core.bench import hashgrid

    calls: dict[tuple[str, str], list[int]] = {}
    real_step = hashgrid._step

    def counted_step(encoding, x, grad, mode):  # records the batch of every timed call, per backend and mode
        run = real_step(encoding, x, grad, mode)
        key = (encoding.config.backend, mode)

        def counted() -> None:
            calls.setdefault(key, []).append(x.shape[0])
            run()
        return counted

    monkeypatch.setattr(hashgrid, "_step", counted_step)
    config = HashGridConfig(levels=6, log2_hashmap_size=14)  # small table: the naive backward stays cheap
    r = hashgrid.measure(config, batch=2048, repeats=3)
    assert r["backend"] == "cpp" and r["levels"] == 6 and r["params"] == HashGridEncoding(config).table.numel()
    # like with like: every backend and mode ran the same batch the same number of times (1 warm-up + 3)
    assert set(calls) == {(b, m) for b in hashgrid.BACKENDS for m in hashgrid.MODES}
    assert all(batches == [2048] * 4 for batches in calls.values()), calls
    assert r["batch"] == 2048 and r["repeats"] == 3
    for mode in hashgrid.MODES:
        s = r["spread"][f"{mode}_speedup"]
        assert s["min"] <= s["median"] <= s["max"]
    # The fused training step (forward + backward) is 10-100x the naive formulation on the same batch
    # (median of the per-repetition ratios). On a machine shared with other jobs the median fell to 1.6x
    # once (a benchmark and a test run beside it), so the best repetition is pinned: a kernel that lost its
    # speed (a fallback to the naive code) gives ~1x in every one. The forward alone is a few milliseconds
    # at this batch, where a loaded machine's noise swamps it (0.7x was seen once beside a running
    # benchmark), so it is reported, not pinned.
    assert r["spread"]["train_speedup"]["max"] > 2


def test_without_a_compiler_auto_falls_back_to_torch_with_a_warning(monkeypatch, caplog):
    from avatarpose_core.avatar import hash_kernels_cpp

    monkeypatch.setenv("CXX", "/nonexistent/c++")
    hash_kernels_cpp.load_library.cache_clear()
    try:
        enc = HashGridEncoding(HashGridConfig(levels=2, log2_hashmap_size=8))
        with caplog.at_level("WARNING"):
            assert enc.backend_for(torch.device("cpu")) == "torch"
        assert "falling back to the torch backend" in caplog.text
        assert enc(torch.rand(5, 3)).shape == (5, 4)
    finally:
        hash_kernels_cpp.load_library.cache_clear()
