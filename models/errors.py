"""The project's exceptions: one root, ``RigreplayError``, and its families. Every family also
inherits the builtin it resembles, so ``except ValueError`` keeps working for callers that
expect one.

    RigreplayError
      ArgumentError (ValueError)        a value outside its domain: a function's argument, a CLI flag
      ModelError                        the physics core
        ParameterError (ValueError)     a tire/rig file or value is invalid (names file, key, reason)
        IdentificationError (ValueError) the data do not determine a parameter
        SimulationError (RuntimeError)  an integration failed or a rig test did not complete
        UnsolvableModelError (ArithmeticError) no finite Jacobian / eigenvalues with these parameters
      InputFileError (ValueError)       a file that is a FIFO, a device, a folder or too large to read
      DecodeError (decoders)            a log cannot be read (names the file)
      ReplayError (replay)              analysis and output; OutputError for what cannot be written

The root lives here, in the physics core, because it is the one package every other imports;
``rigreplay.decoders`` and ``rigreplay.replay`` add their families on top of it.
"""
from __future__ import annotations


class RigreplayError(Exception):
    """Root of every error rigreplay raises on purpose; the CLI prints it as one line."""


class ArgumentError(RigreplayError, ValueError):
    """A value outside its domain. ``source`` names the argument (or file) it came from."""

    def __init__(self, source: str, what: str):
        self.source = source
        self.what = what
        super().__init__(f"{source}: {what}")


class ModelError(RigreplayError):
    """Root of every error raised by ``rigreplay.models``."""


class ParameterError(ModelError, ValueError):
    """A parameter file or value is invalid. The message names the file, the key and why."""

    def __init__(self, source: str, key: str | None, reason: str):
        self.source = source
        self.key = key
        self.reason = reason
        super().__init__(f"{source}: {reason}" if key is None else f"{source}: {key}: {reason}")


class IdentificationError(ModelError, ValueError):
    """The measured data do not determine the parameter asked for (the message says why)."""


class SimulationError(ModelError, RuntimeError):
    """An integration failed, or a rig test did not reach the state it needed."""


class UnsolvableModelError(ModelError, ArithmeticError):
    """The model cannot be solved with these parameters (a Jacobian that is not finite, eigenvalues
    that do not converge): the message says where and which parameters to check."""


class InputFileError(RigreplayError, ValueError):
    """A file given to read is not one that can be read safely: a FIFO, a device, a folder, or
    larger than such a file may be. ``source`` names it."""

    def __init__(self, source: str, what: str):
        self.source = source
        self.what = what
        super().__init__(f"{source}: {what}")


# (the one check of a path before it is read: the error root is the one module every package may
# import, so the primitive lives beside its error; ``decoders/safe_io.py`` is its interface)

def _kind(mode: int) -> str | None:
    import stat

    kinds = ((stat.S_ISFIFO, "a FIFO (named pipe)"), (stat.S_ISCHR, "a character device"),
             (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket"), (stat.S_ISDIR, "a folder"))
    return next((name for test, name in kinds if test(mode)), None if stat.S_ISREG(mode) else "not a regular file")


def _size_text(n: int) -> str:
    return f"{n / (1 << 20):.1f} MB" if n >= 1 << 20 else f"{n} bytes"


def check_regular_file(path, *, what: str, max_bytes: int | None = None) -> int:
    """The size of ``path`` when it is a regular file (links followed) of at most ``max_bytes``;
    ``InputFileError`` for a FIFO, a device, a socket or a folder (reading one would block or never
    end) and for a larger file; ``FileNotFoundError`` when it does not exist. Opens nothing."""
    import os

    st = os.stat(path)  # FileNotFoundError / PermissionError as they are: the CLI prints them
    real = os.path.realpath(path)
    if real.startswith(("/proc/", "/sys/")):  # the system's own files, regular to stat: its environment, its keys
        raise InputFileError(str(path), f"the {what} is a special file of the system ({real.split('/')[1]}), "
                                        "not a file to read")
    kind = _kind(st.st_mode)
    if kind is not None:
        raise InputFileError(str(path), f"the {what} is {kind}, not a regular file")
    if max_bytes is not None and st.st_size > max_bytes:
        raise InputFileError(str(path), f"the {what} is {_size_text(st.st_size)}, more than the "
                                        f"{_size_text(max_bytes)} a {what} may have")
    return st.st_size


def read_regular_file(path, *, what: str, max_bytes: int) -> bytes:
    """The bytes of ``path`` by ``check_regular_file``'s rules, checked again on the opened file
    (never blocking: a FIFO swapped in between is opened non-blocking and refused) and read at
    most ``max_bytes`` + 1 (a file that grows past the limit while read is refused too)."""
    import os

    check_regular_file(path, what=what, max_bytes=max_bytes)
    fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_NOCTTY", 0))
    try:
        kind = _kind(os.fstat(fd).st_mode)
        if kind is not None:
            raise InputFileError(str(path), f"the {what} is {kind}, not a regular file")
        chunks, n = [], 0
        while n <= max_bytes:
            b = os.read(fd, min(1 << 20, max_bytes + 1 - n))
            if not b:
                break
            chunks.append(b)
            n += len(b)
    finally:
        os.close(fd)
    if n > max_bytes:
        raise InputFileError(str(path), f"the {what} is more than the {_size_text(max_bytes)} a {what} may have")
    return b"".join(chunks)
