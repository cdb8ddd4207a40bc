"""The one error class of the body package."""


class BodyModelError(ValueError):
    """A body model file, parameter or joint set is missing, malformed or refused; the message names it."""
