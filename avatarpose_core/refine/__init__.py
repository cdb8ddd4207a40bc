"""Avatar-guided pose refinement (AvatarPose): alternating avatar learning and pose optimisation.

Module map: `config` (typed configs, presets, ablations), `parameters` (pose = pose0 + MLP(pose0), per-frame
root and translation deltas, shared shape delta), `priors` (angle prior, pose change, temporal terms),
`rays` (mask / edge band / box ray sampling), `pose_stage` (one pose block), `refiner` (`Refiner`: the
window-level contract).
"""
from avatarpose_core.refine.config import (ABLATIONS, PoseLossWeights, PoseOptimConfig, PoseRaySampling,
                                           RefineConfig)
from avatarpose_core.refine.errors import RefineError
from avatarpose_core.refine.parameters import PoseParameters, PoseTensors
from avatarpose_core.refine.refiner import RefineResult, Refiner, RefineStats

__all__ = ["ABLATIONS", "PoseLossWeights", "PoseOptimConfig", "PoseParameters", "PoseRaySampling", "PoseTensors",
           "RefineConfig", "RefineError", "RefineResult", "RefineStats", "Refiner"]
