"""Compiled frame readers for the three formats rig logs come in most: BLF, ASC, candump; and
MF4 bus logging read as arrays from the file's blocks (``mf4_blocks.py``; asammdf's
arrays where that reader declines a file: ``mf4.py``).

python-can's readers build one ``can.Message`` per frame in Python (≈0.2–0.3 M frames/s);
these parse the whole file with numba into column arrays and give *the same frames*
(count, ids, flags, DLC, payload, timestamps to the bit) as python-can's reader — the tests
compare both on every python-can test log and on the sample logs.

Each parser handles the constructs rig logs use and reports anything else by status
``FALLBACK``; ``read_fast`` then returns ``None`` and the caller uses python-can's own reader
for that file, so an exotic file is slower, never wrong.  Timestamps are parsed the way
Python's ``float()`` does (one correctly rounded division of an exact integer mantissa by an
exact power of ten); a mantissa beyond 2**53 falls back too.

Semantics copied from python-can 4.6 (``can/io/blf.py``, ``asc.py``, ``canutils.py``):
BLF objects may straddle containers (the decompressed containers form one stream), a
container cut short yields the frames in its readable part; ASC timestamps are relative (the
reader's default), the line ending the header is consumed; candump channels are strings
unless all digits.
"""
from __future__ import annotations

import gzip
import zlib
from pathlib import Path

from .common import RawFrames
from .text_stream import Unparsed

__all__ = ["RawFrames", "Unparsed", "iter_fast", "read_fast"]

# Which format has which compiled reader (of the whole file, in batches, by path): its record in
# ``decoders/formats.py`` (``CAN_FORMATS``).


def iter_fast(path: Path, fmt, *, index=None, plan=None):
    """Frames through a compiled parser as an iterator of ``RawFrames`` batches (the last one's
    ``incomplete`` says why the log breaks off) and ``Unparsed`` stretches of a text log for
    python-can, or ``None`` when the whole file needs python-can. ``fmt``: the log's
    ``formats.LogFormat``; ``index`` / ``plan`` go to a reader of groups of containers (the
    record's ``indexed``), others ignore them."""
    batched = None if fmt.gz else fmt.can.function("batches")
    if batched is None:
        whole = read_fast(path, fmt)
        return None if whole is None else iter([whole])
    if fmt.can.indexed:
        return batched(_mapped(path), path, index=index, plan=plan)
    return batched(_mapped(path), path)


def _mapped(path: Path):
    """The file's bytes, memory-mapped (read as the parser gets to them, not all up front)."""
    import mmap

    with open(path, "rb") as f:
        if f.seek(0, 2) == 0:
            return b""
        return mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ)


def read_fast(path: Path, fmt) -> RawFrames | None:
    """Frames through a compiled parser, or ``None`` when this file needs python-can's reader
    (``fmt``: the log's ``formats.LogFormat``)."""
    spec = fmt.can
    by_path = None if fmt.gz else spec.function("by_path")
    if by_path is not None:
        return by_path(path)
    parser = spec.function("whole")
    if parser is None or (fmt.gz and not spec.compiled_gz):
        return None
    raw = path.read_bytes()
    if fmt.gz:
        try:
            raw = gzip.decompress(raw)
        except (OSError, EOFError, zlib.error):
            return None
    return parser(raw, path)
