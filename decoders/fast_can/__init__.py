"""Compiled frame readers for the three formats rig logs come in most: BLF, ASC, candump; and
MF4 bus logging read as arrays through asammdf (``mf4.py``).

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

from .asc import _asc, asc_batches
from .blf import _blf, blf_batches
from .candump import _candump, candump_batches
from .common import RawFrames
from .mf4 import read_mf4
from .text_stream import Unparsed

__all__ = ["FAST_READERS", "PATH_READERS", "RawFrames", "Unparsed", "iter_fast", "read_fast"]

# suffix (without .gz) -> parser of the file's bytes; None from a parser means "use python-can"
FAST_READERS = {".blf": _blf, ".asc": _asc, ".log": _candump}
# suffix -> reader of the file by path (MF4: asammdf reads it, as arrays)
PATH_READERS = {".mf4": read_mf4}


# suffix -> reader of the file's bytes in batches (bounded memory); the others give one batch
BATCH_READERS = {".blf": blf_batches, ".asc": asc_batches, ".log": candump_batches}


def iter_fast(path: Path, suffix: str):
    """Frames through a compiled parser as an iterator of ``RawFrames`` batches (the last one's
    ``incomplete`` says why the log breaks off) and ``Unparsed`` stretches of a text log for
    python-can, or ``None`` when the whole file needs python-can."""
    batched = BATCH_READERS.get(suffix)
    if batched is None:
        whole = read_fast(path, suffix)
        return None if whole is None else iter([whole])
    return batched(_mapped(path), path)


def _mapped(path: Path):
    """The file's bytes, memory-mapped (read as the parser gets to them, not all up front)."""
    import mmap

    with open(path, "rb") as f:
        if f.seek(0, 2) == 0:
            return b""
        return mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ)


def read_fast(path: Path, suffix: str) -> RawFrames | None:
    """Frames through a compiled parser, or ``None`` when this file needs python-can's reader."""
    base = suffix.removesuffix(".gz")
    if suffix in PATH_READERS:
        return PATH_READERS[suffix](path)
    parser = FAST_READERS.get(base)
    if parser is None or (suffix.endswith(".gz") and base == ".blf"):
        return None
    raw = path.read_bytes()
    if suffix.endswith(".gz"):
        try:
            raw = gzip.decompress(raw)
        except (OSError, EOFError, zlib.error):
            return None
    return parser(raw, path)
