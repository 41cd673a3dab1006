"""Text logs (candump, ASC) a stretch of lines at a time: the file (memory-mapped) is cut after a
line break every ``CHUNK_BYTES`` and each stretch parsed by the compiled parser, so memory stays
bounded whatever the log's length. A stretch the parser declines (a frame kind only python-can
reads, e.g. an error frame in the middle of an hour of data) comes out ``Unparsed``: its lines,
with the header they need, for python-can's reader (``can_frames``) — the rest stays compiled."""
from __future__ import annotations

import dataclasses
import mmap
from dataclasses import dataclass
from pathlib import Path

CHUNK_BYTES = 16 << 20


@dataclass(frozen=True)
class Unparsed:
    """Lines of a text log for python-can's reader of ``base`` (".log", ".asc"); ``incomplete``
    as for ``RawFrames`` (set on the log's last stretch)."""

    text: bytes
    base: str
    incomplete: str | None = None


def line_chunks(raw, start: int, chunk_bytes: int):
    """(lo, hi) byte ranges of ``raw`` from ``start``, each ending just after a line break (the
    last at the end of the file)."""
    lo, n = start, len(raw)
    while lo < n:
        hi = min(lo + chunk_bytes, n)
        if hi < n:
            nl = raw.find(b"\n", hi - 1)
            hi = n if nl < 0 else nl + 1
        yield lo, hi
        lo = hi


def text_batches(raw, path: Path, *, base: str, start: int, header: bytes, parse, incomplete, chunk_bytes=None):
    """None when python-can must read the whole file (its first stretch is declined), else an
    iterator of ``RawFrames`` | ``Unparsed``. ``parse(lines, path)`` is the compiled parser of
    one stretch (None: declined); ``incomplete(raw)`` says why the log breaks off, if it does."""
    from . import text_stream

    chunks = list(line_chunks(raw, start, text_stream.CHUNK_BYTES if chunk_bytes is None else chunk_bytes))
    if not chunks:
        chunks = [(start, start)]
    first = parse(raw[chunks[0][0]:chunks[0][1]], path)
    if first is None:
        return None

    released = [0]

    def release(hi: int) -> None:  # a memory-mapped file's pages read so far are let go (not held as RSS)
        end = hi // mmap.PAGESIZE * mmap.PAGESIZE
        if isinstance(raw, mmap.mmap) and end > released[0]:
            raw.madvise(mmap.MADV_DONTNEED, released[0], end - released[0])
            released[0] = end

    release(chunks[0][1])

    def rest():
        for k, (lo, hi) in enumerate(chunks):
            lines = raw[lo:hi]
            release(hi)
            got = first if k == 0 else parse(lines, path)
            got = got if got is not None else Unparsed(bytes(header) + lines, base)
            yield dataclasses.replace(got, incomplete=incomplete(raw)) if k == len(chunks) - 1 else got

    return rest()
