import pytest
import torch

from avatarpose_core.avatar.compositing import (composite_rays, composite_weights, person_opacity, ray_sum,
                                                sort_samples, transmittance)

pytestmark = pytest.mark.usefixtures("single_thread")


def dense_reference(sigma, delta):
    """Classic NeRF compositing of one ray: w_i = prod_{j<i}(1 - a_j) a_i."""
    alpha = 1 - torch.exp(-torch.relu(sigma) * delta)
    T = torch.cumprod(torch.cat([torch.ones(1), 1 - alpha[:-1]]), 0)
    return T * alpha


def test_packed_weights_equal_dense_reference_and_sum_to_opacity():
    g = torch.Generator().manual_seed(0)
    counts = [5, 1, 17, 9]
    sigma = torch.randn(sum(counts), generator=g) * 50
    delta = torch.rand(sum(counts), generator=g) * 0.02
    ray = torch.repeat_interleave(torch.arange(4), torch.tensor(counts))
    w = composite_weights(sigma, delta, ray)
    start = 0
    for r, c in enumerate(counts):
        assert torch.allclose(w[start:start + c], dense_reference(sigma[start:start + c], delta[start:start + c]),
                              atol=1e-6)
        start += c
    rgb = torch.rand(len(sigma), 3, generator=g)
    colour, opacity, depth = composite_rays(w, rgb, torch.rand(len(sigma)), ray, 5, torch.tensor([1.0, 1.0, 1.0]))
    assert torch.allclose(opacity[:4], ray_sum(w, ray, 5)[:4])
    assert opacity[4] == 0 and torch.allclose(colour[4], torch.ones(3))  # a ray with no samples is background
    assert (opacity <= 1 + 1e-6).all()


def test_transmittance_keeps_precision_in_long_batches():
    # 20k opaque rays before the one checked: a float32 running sum would swamp its small densities.
    big = torch.full((20000 * 4,), 500.0)
    ray_big = torch.repeat_interleave(torch.arange(20000), 4)
    small = torch.tensor([1.0, 2.0, 3.0])
    sigma = torch.cat([big, small])
    delta = torch.full_like(sigma, 0.01)
    ray = torch.cat([ray_big, torch.full((3,), 20000)])
    T = transmittance(sigma, delta, ray)[-3:]
    expected = torch.exp(-torch.tensor([0.0, 0.01, 0.03]))
    assert torch.allclose(T, expected, atol=1e-6)


def test_sort_samples_orders_by_ray_then_depth_and_person_opacity_splits_weights():
    ray = torch.tensor([1, 0, 1, 0, 1])
    t = torch.tensor([3.0, 2.0, 1.0, 1.0, 2.0])
    order = sort_samples(ray, t)
    assert ray[order].tolist() == [0, 0, 1, 1, 1]
    assert t[order].tolist() == [1.0, 2.0, 1.0, 2.0, 3.0]
    w = torch.tensor([0.1, 0.2, 0.3, 0.4, 0.5])
    person = torch.tensor([0, 1, 1, 0, 1])
    po = person_opacity(w, torch.tensor([0, 0, 1, 1, 1]), person, 2, 2)
    assert torch.allclose(po, torch.tensor([[0.1, 0.2], [0.4, 0.8]]))
