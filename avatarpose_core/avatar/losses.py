"""Losses of avatar learning and pose refinement (pure functions over render outputs).

Choices versus the release: the opacity term offers MSE (the paper's avatar stage) and a true binary
cross-entropy on probabilities (the release applies a logits BCE to a probability, which saturates and
mis-weights the term); the collision loss is symmetric over people (the release only checks person 0's
samples).
"""
from __future__ import annotations

from typing import Sequence

import torch
import torch.nn.functional as F

from avatarpose_core.avatar.deformer import PosedBody
from avatarpose_core.avatar.renderer import RenderSamples

#: -log(exp(-x) + exp(x - 1)) is -0.313262 at x = 0 and x = 1; the offset makes the regulariser zero there.
HARD_SURFACE_OFFSET = 0.313262


def huber_rgb(pred: torch.Tensor, target: torch.Tensor, delta: float = 0.1) -> torch.Tensor:
    """Mean Huber loss (delta 0.1) over pixels and channels of colours (R, 3)."""
    return F.huber_loss(pred, target, delta=delta)


def opacity_loss(opacity: torch.Tensor, mask: torch.Tensor, kind: str = "mse", eps: float = 1e-4,
                 floor: float | None = None) -> torch.Tensor:
    """Rendered opacity (R,) against the (union) foreground mask (R,) in {0, 1}.

    kind "mse": mean (alpha - mask)^2; "bce": binary cross-entropy on the probabilities (clamped to
    [floor or eps, 1 - eps]). A `floor` (e.g. 0.05) makes mask pixels that no avatar reaches give no
    gradient: in pose refinement they are out of reach (beyond the avatars' shell) or another person's,
    and their unbounded -log(alpha) would otherwise steer every step.
    """
    if kind == "mse":
        return ((opacity - mask) ** 2).mean()
    if kind == "bce":
        return F.binary_cross_entropy(opacity.clamp(eps if floor is None else floor, 1.0 - eps), mask)
    raise ValueError(f"opacity_loss: kind must be 'mse' or 'bce', got {kind!r}")


def layer_entropy(person_opacity: torch.Tensor, eps: float = 1e-6) -> torch.Tensor:
    """Instance-entropy term (R, P) -> scalar: -1/(L R) sum a log a, low when each pixel has one owner."""
    a = person_opacity.clamp(eps, 1.0)
    return -(a * torch.log(a)).mean()


def hard_surface(x: torch.Tensor) -> torch.Tensor:
    """mean(-log(exp(-x) + exp(x - 1))) + 0.313262: zero for values at 0 or 1, positive in between."""
    if x.numel() == 0:
        return x.sum()
    return (-torch.log(torch.exp(-x) + torch.exp(x - 1.0))).mean() + HARD_SURFACE_OFFSET


def density_outside(sigma: torch.Tensor, delta: float = 0.01) -> torch.Tensor:
    """Mean opacity 1 - exp(-relu(sigma) delta) of densities (N,) sampled in empty occupancy cells."""
    if sigma.numel() == 0:
        return sigma.sum()
    return (1.0 - torch.exp(-torch.relu(sigma) * delta)).mean()


def point_opacity(sigma: torch.Tensor, delta: float = 0.01) -> torch.Tensor:
    """Per-point opacity 1 - exp(-relu(sigma) delta) used by the collision loss (delta 1 cm)."""
    return 1.0 - torch.exp(-torch.relu(sigma) * delta)


def collision_loss(samples: RenderSamples, avatars: Sequence, bodies: Sequence[PosedBody],
                   delta: float = 0.01) -> torch.Tensor:
    """Symmetric avatar collision: mean over points occupied by two people of the product of opacities.

    For every person p, at p's samples with positive density, every other avatar q is queried at the same
    world points (posed as bodies[q]); the loss is the mean of a_p a_q over the pairs where both are > 0
    (zero if none). Differentiable w.r.t. both avatars' fields and both people's poses.
    """
    total = samples.sigma.new_zeros(())
    count = 0
    for p in range(len(avatars)):
        own = (samples.person == p) & (samples.sigma > 0)
        if not bool(own.any()):
            continue
        points, a_p = samples.points[own], point_opacity(samples.sigma[own], delta)
        for q in range(len(avatars)):
            if q == p:
                continue
            sigma_q, _, keep = avatars[q].query(points, bodies[q], with_color=False)
            product = a_p[keep] * point_opacity(sigma_q, delta)
            hit = product > 0
            total = total + product[hit].sum()
            count += int(hit.sum())
    return total / max(count, 1)


def contact_points(vertices_p: torch.Tensor, vertices_q: torch.Tensor, count: int, spread: float,
                   generator: torch.Generator | None = None) -> torch.Tensor:
    """Points (<= count, 3) near person p's surface (random vertices + Gaussian `spread` metres) that lie
    inside person q's bounding box: where the two can occupy the same space. Empty if the boxes are apart."""
    vp, vq = vertices_p.detach(), vertices_q.detach()
    lo, hi = vq.amin(0) - spread, vq.amax(0) + spread
    near = vp[((vp >= lo) & (vp <= hi)).all(-1)]
    if near.shape[0] == 0:
        return vp.new_zeros((0, 3))
    pick = torch.randint(near.shape[0], (count,), generator=generator).to(vp.device)
    noise = torch.randn(count, 3, generator=generator).to(vp.device) * spread
    return near[pick] + noise


def volume_collision_loss(avatars: Sequence, bodies: Sequence[PosedBody], count: int = 2048,
                          spread: float = 0.02, delta: float = 0.01,
                          generator: torch.Generator | None = None) -> torch.Tensor:
    """Symmetric collision at points sampled where two people meet (not only along camera rays, whose
    samples stop at the first opaque surface and so never see two bodies inside each other): for every
    ordered pair (p, q), points near p's surface inside q's box; the loss is the mean of a_p a_q over the
    points where both avatars have density. Differentiable w.r.t. both fields and both poses."""
    total, count_hit = bodies[0].vertices.new_zeros(()), 0
    for p in range(len(avatars)):
        for q in range(len(avatars)):
            if p == q:
                continue
            points = contact_points(bodies[p].vertices, bodies[q].vertices, count, spread, generator)
            if points.shape[0] == 0:
                continue
            sigma_p, _, keep_p = avatars[p].query(points, bodies[p], with_color=False)
            sigma_q, _, keep_q = avatars[q].query(points, bodies[q], with_color=False)
            a_p = points.new_zeros(points.shape[0]).index_put((keep_p,), point_opacity(sigma_p, delta))
            a_q = points.new_zeros(points.shape[0]).index_put((keep_q,), point_opacity(sigma_q, delta))
            product = a_p * a_q
            hit = product > 0
            total = total + product[hit].sum()
            count_hit += int(hit.sum())
    return total / max(count_hit, 1)
