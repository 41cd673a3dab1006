"""What reading a log noticed (damage, dropped or implausible samples, unknown ids): notes
carried as data on what the reading returns (``Recording.notes``, ``Inventory.notes``), never
through Python's process-global warning filters.

A reader calls ``note(message, category)``. Inside ``collecting()`` the note goes to that
context's list (a ``contextvars`` variable: each thread and each task has its own, so the
threads of a Dask worker never mix their logs' notes; the prefetch thread runs in its caller's
context, ``prefetch.py``). The public openers (``open_recording``, ``open_spans``,
``inventory``) always collect: their notes go on the object they return, or, when the read
ends in an error, onto the exception (``attach``: PEP 678 notes, which the CLI prints as its
warning lines before the error). Only a low-level reader called directly, outside any
collector, falls back to a Python warning of ``category``: nothing else would hear it.
"""
from __future__ import annotations

import contextlib
import contextvars
import warnings
from collections.abc import Iterable, Iterator

_NOTES: contextvars.ContextVar[list[tuple[str, type[Warning]]] | None] = contextvars.ContextVar(
    "rigreplay_notes", default=None)
PREFIX = "reading: "  # how a reading note is marked among an exception's notes


@contextlib.contextmanager
def collecting() -> Iterator[list[tuple[str, type[Warning]]]]:
    """The notes made inside the block, in order, once each: (message, category)."""
    notes: list[tuple[str, type[Warning]]] = []
    token = _NOTES.set(notes)
    try:
        yield notes
    finally:
        _NOTES.reset(token)


class _Said(list):
    """A collector that also tells ``say`` each note as it is made (``saying``)."""

    def __init__(self, say):
        super().__init__()
        self.say = say

    def append(self, item) -> None:
        super().append(item)
        self.say(item[0])


@contextlib.contextmanager
def saying(say) -> Iterator[list[tuple[str, type[Warning]]]]:
    """Like ``collecting``, and each note is passed to ``say(message)`` as it is made: the CLI's
    warning lines for whatever no command shows itself (a fetched log's, a DBC's, a batch's folder)."""
    notes = _Said(say)
    token = _NOTES.set(notes)
    try:
        yield notes
    finally:
        _NOTES.reset(token)


def note(message: str, category: type[Warning] = UserWarning, stacklevel: int = 2) -> None:
    """A note of what reading noticed: into the current collector, else (a reader called directly)
    a warning."""
    notes = _NOTES.get()
    if notes is None:
        warnings.warn(message, category, stacklevel=stacklevel + 1)
    elif all(m != message for m, _ in notes):
        notes.append((message, category))


def forward(notes: Iterable[tuple[str, type[Warning]]]) -> None:
    """Notes collected by an inner opener passed on to an enclosing collector, if there is one
    (a command that opens a log within its own collection); else nothing: they are on the
    returned object."""
    if _NOTES.get() is not None:
        for message, category in notes:
            note(message, category)


@contextlib.contextmanager
def reading() -> Iterator[list[tuple[str, type[Warning]]]]:
    """A public opener's collection: the notes made inside the block (for the object it returns),
    put on the exception that ends the block if one does (``attach``), passed on to an enclosing
    collector when the block ends well (``forward``)."""
    with collecting() as notes:
        try:
            yield notes
        except BaseException as exc:
            attach(exc, notes)
            raise
    forward(notes)


def attach(exc: BaseException, notes: Iterable[tuple[str, type[Warning]]]) -> BaseException:
    """The notes of a read that ended in ``exc`` put on it (``exc.__notes__``, marked ``PREFIX``)."""
    for message, _ in notes:
        exc.add_note(PREFIX + message)
    return exc


def attached(exc: BaseException) -> tuple[str, ...]:
    """The reading notes ``attach`` put on an exception, in order."""
    return tuple(n[len(PREFIX):] for n in getattr(exc, "__notes__", ()) if n.startswith(PREFIX))
