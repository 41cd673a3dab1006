"""Errors a user can act on, and how the CLI prints them."""
from __future__ import annotations

from ..models.errors import RigreplayError


class ReplayError(RigreplayError):
    """Root of the errors raised by ``rigreplay.replay``. ``source`` names the file."""

    def __init__(self, source: str, what: str):
        self.source = source
        self.what = what
        super().__init__(f"{source}: {what}")


class OutputError(ReplayError):
    """An output cannot be written where or as asked (the format, the folder)."""


def user_errors() -> tuple[type[BaseException], ...]:
    """Exception types the CLI reports as ``error: <file>: <what>`` instead of a traceback."""
    return (RigreplayError, OSError)


def describe(exc: BaseException) -> str:
    """How the CLI prints an error: ``<file>: <what>`` for an ``OSError`` naming a file (with a
    recording still being written beside it, if any), else the error's text."""
    if isinstance(exc, OSError) and exc.filename is not None:
        return f"{exc.filename}: {exc.strerror or exc}{_being_recorded(exc)}"
    return str(exc)


def _being_recorded(exc: OSError) -> str:
    """A missing log with a ``live --record`` recording beside it (``run.blf.part``): where it is."""
    from pathlib import Path

    if not isinstance(exc, FileNotFoundError):
        return ""
    part = Path(str(exc.filename) + ".part")  # (live/recorder.part_path)
    if not part.is_file():
        return ""
    return (f"; {part.name} beside it is its recording, still being written (or its `rigreplay live` was killed): "
            "it takes this name when the recording stops")
