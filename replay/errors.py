"""Every error ``rigreplay.replay`` raises, here and nowhere else (one root, ``ReplayError``:
``source``, ``what``), and how the CLI prints them."""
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


class NoLogsError(ReplayError):
    """No log to analyze (an empty folder, a glob matching nothing, every log in the output folder): exit 2."""


class ViewerUnavailable(ReplayError):
    """A spawned viewer cannot show anything here (no display, it failed to start, it exited):
    said in one line, with what to do instead."""

    def __init__(self, what: str):
        self.source, self.what = "viewer", what
        Exception.__init__(self, what)


class PortTakenError(ReplayError):
    """A port the web viewer needs is listened on by another program (named when /proc says)."""

    def __init__(self, port: int, owner: str | None, flag: str):
        self.source, self.port = f"port {port}", port
        self.what = f"taken{f' (by {owner})' if owner else ''}; choose another with {flag}"
        Exception.__init__(self, f"port {port} is {self.what}")


class RemoteError(ReplayError):
    """A URL that cannot be fetched; the message says why (host, refusal, timeout, status)."""


class LiveError(ReplayError):
    """Root of the live session's errors (``source``: the bus or the file)."""


class BusError(LiveError):
    """The bus could not be opened, or went away while the session ran."""
