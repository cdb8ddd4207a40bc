"""The one error class of avatarpose_ros: bad configuration or input, named by file, topic or camera."""


class RefinerError(RuntimeError):
    """The refiner cannot run or cannot use an input; the text names the file, topic or camera at fault."""
