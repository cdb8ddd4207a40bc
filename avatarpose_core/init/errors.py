"""The one error class of the initialisation package."""


class InitError(ValueError):
    """Initialisation input is malformed or inconsistent; the message names the file, line or camera."""
