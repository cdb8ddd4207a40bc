"""The one error class of the synthetic-capture rendering half (scene, export, calibration)."""


class SynthError(ValueError):
    """A scene that cannot be built or written as asked; the message names the field, file or path."""
