"""The one error class of the avatar package."""


class AvatarError(ValueError):
    """Inputs to avatar learning or rendering are malformed; the message names the camera, frame or person."""
