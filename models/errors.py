"""The project's exceptions: one root, ``RigreplayError``, and its families. Every family also
inherits the builtin it resembles, so ``except ValueError`` keeps working for callers that
expect one.

    RigreplayError
      ArgumentError (ValueError)        a value outside its domain: a function's argument, a CLI flag
      ModelError                        the physics core
        ParameterError (ValueError)     a tire/rig file or value is invalid (names file, key, reason)
        IdentificationError (ValueError) the data do not determine a parameter
        SimulationError (RuntimeError)  an integration failed or a rig test did not complete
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
