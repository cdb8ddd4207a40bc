"""avatarpose core: multi-view multi-person 3D pose and shape, initialised from 2D keypoints and refined
with personalised implicit avatars (AvatarPose, ECCV 2024). No ROS imports live here."""

__version__ = "0.1.0"
