"""Synthetic multi-camera captures of people in close interaction, with ground truth.

Motion (what people do): `motion` (`load_bvh_motion`, `procedural_motion`), built on `bvh`, `retarget`,
`procedural`. Rendering (what the cameras see): `scene` (`SceneConfig`, `make_scene` -> `SynthCapture`),
`raster` (z-buffer rasteriser), `texture` (clothing, patterns, room), `clothing` (loose clothes: the
rendered body is not the fitted one), `surface` (mesh smoothing, subdivision), `render` (one view),
`detector` (2D keypoint model, calibrated by `calibrate_detector` with `detector_stats`), `masks`
(segmentation errors), `export` (folder and rosbag2). CLI: `python -m avatarpose_core.synth --help`.

Submodules are imported explicitly (`from avatarpose_core.synth.scene import make_scene`) so that using
one part does not load the others (numba, the body model).
"""
