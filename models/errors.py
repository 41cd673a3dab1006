"""Exceptions of the physics core (one root, subclasses that also inherit a builtin)."""


class ModelError(Exception):
    """Root of every error raised by ``rigreplay.models``."""


class ParameterError(ModelError, ValueError):
    """A parameter file or value is invalid. The message names the file, the key and why."""

    def __init__(self, source: str, key: str | None, reason: str):
        self.source = source
        self.key = key
        self.reason = reason
        super().__init__(f"{source}: {reason}" if key is None else f"{source}: {key}: {reason}")
