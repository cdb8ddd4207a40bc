"""The motion the renderer draws: types and the two ways to make one.

- `load_bvh_motion(paths, ...)`: real two-person motion capture retargeted onto the body model.
- `procedural_motion(name, ...)`: procedural close-contact poses (`PROCEDURAL_MOTIONS`).

Both return a `Motion`: per person `PersonMotion(betas (10,), global_orient (T,3), body_pose (T,69),
transl (T,3))` in the contract's world frame (Z up, floor z = 0), at `fps`, with measured figures
(retargeting error, interpenetration) in `Motion.info`. The figures per take and per motion:
`python -m avatarpose_core.synth.motion_report`.
"""

from .motion_types import Motion, MotionError, PersonMotion
from .procedural import PROCEDURAL_MOTIONS, procedural_motion
from .retarget import closest_contact_time, load_bvh_motion

__all__ = ["Motion", "MotionError", "PersonMotion", "PROCEDURAL_MOTIONS", "closest_contact_time",
           "load_bvh_motion", "procedural_motion"]
