"""Ray sampling for avatar learning: patches inside the mask, uniform rays in its padded bounding box."""
import torch

from avatarpose_core.avatar.views import TrainingView, sample_box_pixels, sample_patches
from avatarpose_core.cameras import camera_ring


def _view(width=64, height=48) -> TrainingView:
    mask = torch.zeros(height, width)
    mask[10:30, 20:40] = 1.0                                        # a 20 x 20 person
    flat = mask.reshape(-1)
    n = width * height
    return TrainingView(0, "cam0", camera_ring(1, width=width, height_px=height)["cam0"], width, height,
                        torch.zeros(n, 3), flat, torch.zeros(n, 3), torch.zeros(n, 3),
                        torch.nonzero(flat, as_tuple=True)[0])


def test_patches_are_square_centred_on_mask_pixels_and_inside_the_image():
    view, size = _view(), 6
    pix = sample_patches(view, 50, size, torch.Generator().manual_seed(0))
    assert pix.shape == (50 * size * size,) and pix.dtype == torch.long
    assert pix.min() >= 0 and pix.max() < view.width * view.height
    patches = pix.reshape(50, size, size)
    rows, cols = patches // view.width, patches % view.width
    assert (rows[:, 1:, :] - rows[:, :-1, :] == 1).all() and (cols[:, :, 1:] - cols[:, :, :-1] == 1).all()
    centres = patches[:, size // 2, size // 2]
    assert view.mask[centres].all()                                 # each patch is centred on the person
    assert view.mask[pix].mean() > 0.6                              # most of its pixels are the person


def test_box_rays_cover_the_padded_mask_box_only():
    view = _view()
    pix = sample_box_pixels(view, 2000, torch.Generator().manual_seed(1), pad=0.25)
    rows, cols = pix // view.width, pix % view.width
    assert rows.min() >= 10 - 5 and rows.max() <= 29 + 5 and cols.min() >= 20 - 5 and cols.max() <= 39 + 5
    assert 0.2 < view.mask[pix].mean() < 0.9                        # inside and around the person


def test_an_empty_mask_gives_no_rays():
    view = _view()
    view.mask_pixels = view.mask_pixels[:0]
    g = torch.Generator().manual_seed(0)
    assert sample_patches(view, 5, 4, g).numel() == 0 and sample_box_pixels(view, 5, g).numel() == 0
