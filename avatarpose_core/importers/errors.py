"""The error of the importers: a recording folder that cannot be read, naming the file at fault."""


class ImporterError(ValueError):
    """A file of a recording folder is missing, malformed or inconsistent with the others; names it."""
