"""Decoder errors: one root, subclasses that also inherit the builtin they resemble."""
from __future__ import annotations


class DecodeError(Exception):
    """Root of the errors raised by ``rigreplay.decoders``; ``source`` names the file."""

    def __init__(self, source: str, what: str):
        self.source = source
        self.what = what
        super().__init__(f"{source}: {what}")


class UnsupportedFormatError(DecodeError, ValueError):
    """No reader for this file suffix."""


class CorruptLogError(DecodeError, ValueError):
    """Nothing could be read from the file."""
