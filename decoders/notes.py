"""What reading a log noticed (damage, dropped or implausible samples, unknown ids): notes
carried on the ``Recording`` instead of Python's process-global warning filters.

A reader calls ``note(message, category)``. Inside ``collecting()`` the note goes to that
context's list (a ``contextvars`` variable: each thread and each task has its own, so the
threads of a Dask worker never mix their logs' notes; the prefetch thread runs in its caller's
context, ``prefetch.py``). Outside one it is a Python warning of ``category``, as before, for
code that calls a reader directly. ``open_recording`` collects and puts the notes on the
``Recording`` (``Recording.notes``) and re-issues them as warnings once, so both ways of
listening hear them.
"""
from __future__ import annotations

import contextlib
import contextvars
import warnings
from collections.abc import Iterator

_NOTES: contextvars.ContextVar[list[tuple[str, type[Warning]]] | None] = contextvars.ContextVar(
    "rigreplay_notes", default=None)


@contextlib.contextmanager
def collecting() -> Iterator[list[tuple[str, type[Warning]]]]:
    """The notes made inside the block, in order, once each: (message, category)."""
    notes: list[tuple[str, type[Warning]]] = []
    token = _NOTES.set(notes)
    try:
        yield notes
    finally:
        _NOTES.reset(token)


def note(message: str, category: type[Warning] = UserWarning, stacklevel: int = 2) -> None:
    """A note of what reading noticed: into the current collector, else a warning."""
    notes = _NOTES.get()
    if notes is None:
        warnings.warn(message, category, stacklevel=stacklevel + 1)
    elif all(m != message for m, _ in notes):
        notes.append((message, category))


def reissue(notes: list[tuple[str, type[Warning]]]) -> None:
    """The collected notes as Python warnings (or into an enclosing collector)."""
    for message, category in notes:
        note(message, category, stacklevel=3)
