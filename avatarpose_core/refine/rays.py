"""Where the pose stage looks: rays inside the union mask, in a band around its edge, and uniform in the
padded mask box (release 60 / 30 / 10 %).

The edge band is where a limb that is off by a few centimetres shows as a silhouette error, so it gets
a share of its own; the uniform rays around the people tell an avatar that leaks outside its mask.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import cv2
import numpy as np
import torch

from avatarpose_core.avatar.views import TrainingView, sample_box_pixels
from avatarpose_core.refine.config import PoseRaySampling


@dataclass
class PoseView:
    """A training view with its flat pixel indices inside the mask and in the edge band."""

    view: TrainingView
    inside: torch.Tensor
    edge: torch.Tensor


def edge_band(mask: np.ndarray, width: int) -> np.ndarray:
    """Boolean (H, W): pixels within `width` pixels of the mask's boundary (either side)."""
    m = (mask > 0).astype(np.uint8)
    kernel = np.ones((2 * width + 1, 2 * width + 1), np.uint8)
    return cv2.dilate(m, kernel) != cv2.erode(m, kernel)


def pose_views(views: Sequence[TrainingView], band_px: int) -> list[PoseView]:
    out = []
    for view in views:
        mask = view.mask.reshape(view.height, view.width).cpu().numpy()
        edge = torch.as_tensor(np.flatnonzero(edge_band(mask, band_px)), device=view.rgb.device)
        out.append(PoseView(view, view.mask_pixels, edge))
    return out


def _pick(pool: torch.Tensor, count: int, generator: torch.Generator) -> torch.Tensor:
    if pool.numel() == 0 or count <= 0:
        return pool[:0]
    return pool[torch.randint(pool.numel(), (count,), generator=generator).to(pool.device)]


def sample_pose_rays(pv: PoseView, config: PoseRaySampling, generator: torch.Generator) -> torch.Tensor:
    """Flat pixel indices (<= rays_per_view,) of one view: inside, edge band and box shares."""
    n = config.rays_per_view
    n_edge = int(round(n * config.edge))
    n_box = int(round(n * config.uniform))
    n_inside = n - n_edge - n_box
    return torch.cat([_pick(pv.inside, n_inside, generator), _pick(pv.edge, n_edge, generator),
                      sample_box_pixels(pv.view, n_box, generator)])
