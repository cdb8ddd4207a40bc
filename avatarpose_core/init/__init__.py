"""Initialisation: per-view 2D keypoints -> associated, triangulated, tracked 3D people -> SMPL fits.

Modules: `openpose` (4DA BODY_25 detection files, PAF assembly), `triangulation` (weighted DLT, RANSAC over
view pairs), `association` (cross-view matching), `tracking` (per-frame tracker with persistent ids),
`temporal` and `sequence` (gap filling, smoothing), `completion` (every joint of a present person filled,
with a per-joint confidence), `skeletons` (Shelf-14 conversion), `smpl_fit` and
`fit2d` (SMPL to 3D joints / to 2D keypoints), `initialiser` (the stage as one object).

`InitConfig` and `Initialiser` are imported on first use: they bring in torch and the body model, which
the tracking modules (numpy and scipy only) do not need, so `import avatarpose_core.init.tracking` stays
quick (the Shelf benchmark's start-up).
"""
from avatarpose_core.init.errors import InitError

__all__ = ["InitConfig", "InitError", "Initialiser"]


def __getattr__(name: str):
    if name in ("InitConfig", "Initialiser"):
        from avatarpose_core.init import initialiser
        return getattr(initialiser, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
