"""Training views: images, masks and rays of the frames of a window, and the people posed in each frame.

Kept apart from the trainer so that pose refinement can reuse the same data and patch sampling.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import cv2
import numpy as np
import torch

from avatarpose_core.avatar.deformer import PosedBody, SkinnedBody, pose_bodies
from avatarpose_core.avatar.errors import AvatarError
from avatarpose_core.avatar.sampler import camera_pixel_rays
from avatarpose_core.cameras import Camera
from avatarpose_core.capture import MultiViewFrame
from avatarpose_core.people import PeopleFrame


@dataclass
class TrainingView:
    """One camera at one frame: its calibration, rgb (H*W, 3) in [0, 1], mask (H*W,) in {0, 1}, rays
    (H*W, 3) x 2, and `mask_pixels` (M,) flat indices inside the mask."""

    frame: int
    camera: str
    calibration: Camera
    width: int
    height: int
    rgb: torch.Tensor
    mask: torch.Tensor
    origins: torch.Tensor
    directions: torch.Tensor
    mask_pixels: torch.Tensor


def build_views(frames: Sequence[MultiViewFrame], cameras: Sequence[str] | None = None,
                device: torch.device | str = "cpu") -> list[TrainingView]:
    """Views of `frames` from the named cameras (all by default). Rays are computed once per camera."""
    rays: dict[str, tuple[torch.Tensor, torch.Tensor]] = {}
    views = []
    for f, frame in enumerate(frames):
        for name in (cameras if cameras is not None else frame.camera_names):
            view = frame[name]
            if view.image is None or view.mask is None:
                raise AvatarError(f"frame {frame.index}, camera {name!r}: avatar learning needs an image and a mask")
            if name not in rays:
                rays[name] = camera_pixel_rays(view.camera, device=device)
            cam = view.camera
            rgb = torch.as_tensor(view.image, device=device).reshape(-1, 3).float() / 255.0
            mask = torch.as_tensor(view.mask > 127, device=device).reshape(-1).float()
            views.append(TrainingView(f, name, cam, cam.width, cam.height, rgb, mask, *rays[name],
                                      torch.nonzero(mask > 0, as_tuple=True)[0]))
    return views


def frame_bodies(body_model: SkinnedBody, people: Sequence[PeopleFrame], track_ids: Sequence[int],
                 hip_angle: float, device: torch.device | str = "cpu") -> list[list[PosedBody]]:
    """Detached posed bodies [frame][person] for fixed poses (avatar learning), people in `track_ids` order."""
    out = []
    for frame in people:
        by_id = {p.track_id: p for p in frame.people}
        missing = [t for t in track_ids if t not in by_id]
        if missing:
            raise AvatarError(f"people frame {frame.index}: no pose for track ids {missing}")
        ps = [by_id[t] for t in track_ids]

        def stack(attr: str) -> torch.Tensor:
            return torch.as_tensor(np.stack([getattr(p, attr) for p in ps]), dtype=torch.float32, device=device)

        # The contract's 10 betas / 69 body-pose values, cut to what this body model takes.
        num_betas = int(getattr(body_model, "num_betas", 10))
        num_pose = 3 * (body_model.lbs_weights.shape[1] - 1)
        with torch.no_grad():
            bodies = pose_bodies(body_model, stack("betas")[:, :num_betas], stack("global_orient"),
                                 stack("body_pose")[:, :num_pose], stack("transl"), hip_angle)
        out.append([b.detached() for b in bodies])
    return out


def sample_patches(view: TrainingView, count: int, size: int, generator: torch.Generator) -> torch.Tensor:
    """Flat pixel indices (count * size^2,) of square patches centred on random mask pixels (clipped)."""
    if view.mask_pixels.numel() == 0 or count == 0:
        return torch.zeros(0, dtype=torch.long, device=view.rgb.device)
    pick = view.mask_pixels[torch.randint(view.mask_pixels.numel(), (count,), generator=generator)]
    row = (pick // view.width).clamp(size // 2, view.height - (size - size // 2))
    col = (pick % view.width).clamp(size // 2, view.width - (size - size // 2))
    off = torch.arange(size, device=pick.device) - size // 2
    rows = row[:, None, None] + off[None, :, None]
    cols = col[:, None, None] + off[None, None, :]
    return (rows * view.width + cols).reshape(-1)


def sample_box_pixels(view: TrainingView, count: int, generator: torch.Generator, pad: float = 0.15) -> torch.Tensor:
    """Flat indices (count,) uniform in the mask's bounding box padded by `pad` of its size (teaches the
    avatar where it is not)."""
    if view.mask_pixels.numel() == 0 or count == 0:
        return torch.zeros(0, dtype=torch.long, device=view.rgb.device)
    rows, cols = view.mask_pixels // view.width, view.mask_pixels % view.width
    r0, r1, c0, c1 = int(rows.min()), int(rows.max()), int(cols.min()), int(cols.max())
    dr, dc = int(pad * (r1 - r0 + 1)), int(pad * (c1 - c0 + 1))
    r0, r1 = max(0, r0 - dr), min(view.height - 1, r1 + dr)
    c0, c1 = max(0, c0 - dc), min(view.width - 1, c1 + dc)
    r = torch.randint(r0, r1 + 1, (count,), generator=generator)
    c = torch.randint(c0, c1 + 1, (count,), generator=generator)
    return (r * view.width + c).to(view.rgb.device)   # drawn by the (CPU) generator


def visible_vertex_colours(vertices: Sequence[np.ndarray], view: TrainingView, tolerance: float = 0.02,
                           splat: int = 1) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Colours of the vertices seen by one view, with occlusion between people.

    A point z-buffer of all people's vertices (each splatted over (2 splat + 1)^2 pixels) decides
    visibility: a vertex is seen if it is within `tolerance` metres of the nearest depth at its pixel
    and inside the mask.
    Args:
        vertices: per person (V_p, 3) world vertices of this view's frame.
    Returns:
        per person colours (V_p, 3) float in [0, 1] and seen (V_p,) bool.
    """
    cam = view.calibration
    sizes = [len(v) for v in vertices]
    X = np.concatenate(vertices)
    z = cam.depth(X)
    uv = np.round(cam.project(X)).astype(np.int64)
    inside = (z > 0.05) & (uv[:, 0] >= 0) & (uv[:, 0] < cam.width) & (uv[:, 1] >= 0) & (uv[:, 1] < cam.height)
    pix = np.where(inside, uv[:, 1] * cam.width + uv[:, 0], 0)
    zbuf = np.full(cam.width * cam.height, np.inf, dtype=np.float32)
    np.minimum.at(zbuf, pix[inside], z[inside].astype(np.float32))
    k = 2 * splat + 1
    zmin = cv2.erode(zbuf.reshape(cam.height, cam.width), np.ones((k, k), np.uint8)).reshape(-1)
    mask = view.mask.cpu().numpy() > 0
    seen = inside & (z <= zmin[pix] + tolerance) & mask[pix]
    colours = view.rgb.cpu().numpy()[pix]
    out_c, out_s, start = [], [], 0
    for n in sizes:
        out_c.append(colours[start:start + n])
        out_s.append(seen[start:start + n])
        start += n
    return out_c, out_s


def mean_vertex_colours(views: Sequence[TrainingView], bodies: Sequence[Sequence[PosedBody]]
                        ) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Per person the mean colour (V, 3) of each vertex over every view that sees it, and seen (V,)."""
    sums = counts = None
    for view in views:
        verts = [b.vertices.detach().cpu().double().numpy() for b in bodies[view.frame]]
        colours, seen = visible_vertex_colours(verts, view)
        if sums is None:
            sums = [np.zeros((len(v), 3)) for v in verts]
            counts = [np.zeros(len(v)) for v in verts]
        for p in range(len(verts)):
            sums[p][seen[p]] += colours[p][seen[p]]
            counts[p] += seen[p]
    return ([s / np.maximum(c, 1)[:, None] for s, c in zip(sums, counts)], [c > 0 for c in counts])
