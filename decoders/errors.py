"""Every error and warning ``rigreplay.decoders`` raises or issues, here and nowhere else: one
root, ``DecodeError`` (``source``, ``what``), subclasses that also inherit the builtin they
resemble; the warnings reading a log issues (truncated, timestamps, undecoded frames)."""
from __future__ import annotations

from ..models.errors import RigreplayError


class DecodeError(RigreplayError):
    """Root of the errors raised by ``rigreplay.decoders``; ``source`` names the file."""

    def __init__(self, source: str, what: str):
        self.source = source
        self.what = what
        super().__init__(f"{source}: {what}")


class UnsupportedFormatError(DecodeError, ValueError):
    """No reader for this file suffix."""


class CorruptLogError(DecodeError, ValueError):
    """Nothing could be read from the file."""


def not_content_hint(path) -> str | None:
    """Why a file that should be binary is not: a Git LFS / git-annex pointer, not the data."""
    try:
        with open(path, "rb") as f:
            head = f.read(64)
    except OSError:
        return None
    if head.startswith(b"version https://git-lfs"):
        return "is a Git LFS pointer, not the log itself (fetch it with `git lfs pull`)"
    if b"annex" in head and b"/" in head and len(head) < 64:
        return "is a git-annex pointer, not the log itself (fetch it with `git annex get`)"
    return None


class McapTopicError(DecodeError, KeyError):
    """A topic asked for is not in the file."""

    def __str__(self) -> str:  # KeyError would quote the message
        return f"{self.source}: {self.what}"


class DbcError(DecodeError, ValueError):
    """The DBC file cannot be loaded."""


class MappingError(DecodeError, ValueError):
    """The channel mapping is malformed, or names a signal/topic the log does not have."""


class TimestampWarning(UserWarning):
    """Timestamps went backwards or repeated; the series was sorted and duplicates dropped."""


class DecodeWarning(UserWarning):
    """Frames were left undecoded (unknown id, too short); the counts are in the message."""


class TruncatedLogWarning(UserWarning):
    """The log ended early or broke off; what was read before is kept."""
