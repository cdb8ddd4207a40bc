# One person's SMPL body: shape, pose and root placement, plus the 3D joints they imply.
#
# Conventions (see avatarpose docs/architecture.md):
# - Rotations are axis-angle vectors (rotation axis scaled by the angle in radians), as SMPL uses them.
# - The world frame is right-handed, Z up, floor at z = 0 (REP-103); it is the frame_id of the enclosing
#   SMPLPersonArray header. The body model's canonical space is SMPL's (Y up, facing +Z); global_orient
#   carries the rotation from canonical space into the world frame.
# - Joint order of body_pose is SMPL's kinematic order without the root: joints 1..23
#   (L_hip, R_hip, spine1, L_knee, R_knee, spine2, L_ankle, R_ankle, spine3, L_foot, R_foot, neck,
#   L_collar, R_collar, head, L_shoulder, R_shoulder, L_elbow, R_elbow, L_wrist, R_wrist, L_hand, R_hand),
#   three axis-angle components each.
# - Units: metres, radians.

# Identity of the person, stable over time within one sequence (>= 0; -1 if not tracked).
int32 track_id

# Body model these parameters belong to, e.g. "smpl" or "avatarpose_open_v1". Parameters of one model
# are not meaningful in another; empty if unknown.
string body_model

# Shape coefficients (usually 10), unitless, in the body model's PCA shape space.
float32[] betas

# Root (pelvis) rotation, axis-angle, radians: canonical body space -> world frame.
float32[3] global_orient

# Relative rotations of SMPL joints 1..23 w.r.t. their parents, axis-angle, radians (23 x 3, row-major).
float32[69] body_pose

# Root translation in the world frame, metres (SMPL's transl: added after posing, not the pelvis position).
float32[3] transl

# Name of the joint set of `joints`: "smpl24" (the 24 SMPL joints, the default), "coco17", "body25", ...
string joint_set "smpl24"

# Posed 3D joints in the world frame, metres, in the order of joint_set.
geometry_msgs/Point[] joints

# Per-joint confidence in [0, 1], same length as joints (empty if not estimated).
float32[] joint_confidence

# Overall confidence of this person's estimate in [0, 1].
float32 confidence
