"""Image metrics of rendered avatars against a held-out view: PSNR inside the people's box, mask IoU."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np
import torch

from avatarpose_core.avatar.deformer import PosedBody
from avatarpose_core.avatar.person import PersonAvatar
from avatarpose_core.avatar.renderer import LayeredRenderer
from avatarpose_core.avatar.sampler import camera_pixel_rays
from avatarpose_core.cameras import Camera


@dataclass
class ViewScores:
    """psnr (dB) inside the mask's bounding box, against the masked ground truth; iou of opacity > 0.5."""

    psnr: float
    iou: float


def mask_box(mask: np.ndarray, pad: int = 4) -> tuple[slice, slice]:
    """Row and column slices of the bounding box of mask (H, W) > 0, padded by `pad` pixels."""
    rows, cols = np.nonzero(mask)
    if rows.size == 0:
        return slice(0, 0), slice(0, 0)
    h, w = mask.shape
    return (slice(max(0, rows.min() - pad), min(h, rows.max() + pad + 1)),
            slice(max(0, cols.min() - pad), min(w, cols.max() + pad + 1)))


def psnr(pred: np.ndarray, target: np.ndarray) -> float:
    """PSNR in dB of float images in [0, 1] (any shape)."""
    mse = float(np.mean((pred.astype(np.float64) - target.astype(np.float64)) ** 2))
    return float("inf") if mse == 0 else 10.0 * np.log10(1.0 / mse)


def masked_target(image: np.ndarray, mask: np.ndarray, background: Sequence[float]) -> np.ndarray:
    """Ground truth (H, W, 3) float in [0, 1]: the image inside the mask, the background colour outside
    (the avatars model the people, not the room)."""
    m = (mask > 127)[..., None] if mask.dtype == np.uint8 else mask[..., None].astype(bool)
    return np.where(m, image.astype(np.float64) / 255.0, np.asarray(background, dtype=np.float64))


def render_camera(renderer: LayeredRenderer, camera: Camera, avatars: Sequence[PersonAvatar],
                  bodies: Sequence[PosedBody], chunk: int = 16384) -> tuple[np.ndarray, np.ndarray]:
    """Render a whole camera image: colour (H, W, 3) float in [0, 1] and opacity (H, W)."""
    device = bodies[0].vertices.device if len(bodies) else torch.device("cpu")
    o, d = camera_pixel_rays(camera, device=device)
    rgb, alpha = renderer.render_image(o, d, avatars, bodies, chunk)
    return (rgb.clamp(0, 1).reshape(camera.height, camera.width, 3).cpu().numpy(),
            alpha.reshape(camera.height, camera.width).cpu().numpy())


def score_view(rgb: np.ndarray, alpha: np.ndarray, image: np.ndarray, mask: np.ndarray,
               background: Sequence[float]) -> ViewScores:
    """Scores of a render (rgb (H, W, 3), alpha (H, W)) against image (H, W, 3) uint8 and mask (H, W)."""
    gt_mask = mask > 127 if mask.dtype == np.uint8 else mask.astype(bool)
    rows, cols = mask_box(gt_mask)
    target = masked_target(image, mask, background)
    pred_mask = alpha > 0.5
    union = np.logical_or(pred_mask, gt_mask).sum()
    iou = float(np.logical_and(pred_mask, gt_mask).sum() / union) if union else 1.0
    return ViewScores(psnr(rgb[rows, cols], target[rows, cols]), iou)
