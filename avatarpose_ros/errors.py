"""The error class of avatarpose_ros (bad configuration or input, named by file, topic or camera), and the
subclass for an input with nothing usable in it (its own exit status)."""


class RefinerError(RuntimeError):
    """The refiner cannot run or cannot use an input; the text names the file, topic or camera at fault."""


class InputUnusableError(RefinerError):
    """The input holds nothing the refiner can use: not a readable bag, no usable camera or calibration
    (exit status 4, `ExitStatus.NOTHING_USABLE`)."""
