"""The refinement package's one error class."""


class RefineError(ValueError):
    """Refinement cannot run on what it was given; the message names the frame, person or setting."""
