"""All calibration readers and writers in one place (they live one per format in `cameras/formats/`)."""
from avatarpose_core.cameras.formats import *  # noqa: F401,F403
from avatarpose_core.cameras.formats import __all__  # noqa: F401
