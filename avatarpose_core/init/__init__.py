"""Initialisation: per-view 2D keypoints -> associated, triangulated, tracked 3D people -> SMPL fits.

Modules: `openpose` (4DA BODY_25 detection files, PAF assembly), `triangulation` (weighted DLT, RANSAC over
view pairs), `association` (cross-view matching), `tracking` (per-frame tracker with persistent ids),
`temporal` and `sequence` (gap filling, smoothing), `skeletons` (Shelf-14 conversion), `smpl_fit` and
`fit2d` (SMPL to 3D joints / to 2D keypoints), `initialiser` (the stage as one object).
"""
from avatarpose_core.init.errors import InitError
from avatarpose_core.init.initialiser import InitConfig, Initialiser

__all__ = ["InitConfig", "InitError", "Initialiser"]
