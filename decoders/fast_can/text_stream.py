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


def line_chunks(raw, start: int, chunk_bytes: int, end: int | None = None):
    """(lo, hi) byte ranges of ``raw`` from ``start`` to ``end`` (default: its length), each ending
    just after a line break (the last at ``end``)."""
    lo, n = start, len(raw) if end is None else end
    while lo < n:
        hi = min(lo + chunk_bytes, n)
        if hi < n:
            nl = raw.find(b"\n", hi - 1)
            hi = n if nl < 0 else nl + 1
        yield lo, hi
        lo = hi


def text_batches(raw, path: Path, *, base: str, start: int, header: bytes, parse, incomplete, chunk_bytes=None):
    """None when python-can must read the whole file (its first stretch is declined), else an
    iterator of ``RawFrames`` | ``Unparsed``. ``parse(lines, path, offset)`` is the compiled
    parser of one stretch (None: declined); ``incomplete(raw)`` says why the log breaks off, if it
    does. A last line without its line break (a log cut mid-line) is not parsed: the last batch
    says the log was cut there."""
    from . import text_stream

    end, why_cut = _complete_lines(raw, start)
    chunks = list(line_chunks(raw, start, text_stream.CHUNK_BYTES if chunk_bytes is None else chunk_bytes, end))
    if not chunks:
        chunks = [(start, start)]
    first = parse(raw[chunks[0][0]:chunks[0][1]], path, chunks[0][0])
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
            got = first if k == 0 else parse(lines, path, lo)
            got = got if got is not None else Unparsed(bytes(header) + lines, base)
            if k == len(chunks) - 1:
                why = "; ".join(w for w in (why_cut, incomplete(raw)) if w) or None
                got = dataclasses.replace(got, incomplete=why)
            yield got

    return rest()


def _complete_lines(raw, start: int) -> tuple[int, str | None]:
    """Where the log's complete lines end, and why it is cut when its last line has no line break."""
    n = len(raw)
    if n <= start or raw[n - 1:n] in (b"\n", b"\r"):
        return n, None
    nl = raw.rfind(b"\n", start)
    end = start if nl < 0 else nl + 1
    return end, f"its last line is cut ({n - end} bytes after the last line break: the log breaks off mid-line)"


def _time_text(t_s: float) -> str:
    import datetime as dt

    if t_s > 1e8:  # absolute (epoch) timestamps
        return dt.datetime.fromtimestamp(t_s, dt.timezone.utc).isoformat(timespec="milliseconds")
    return f"t = {t_s:.3f} s"


def note_damaged_lines(path: Path, base: str, offset: int, damaged: list, t_s) -> None:
    """One note for the damaged lines a stretch of a text log skipped: how many, and where the
    first is (its byte in the file, the time of the frame before it)."""
    from ..can_frames import TruncatedLogWarning
    from ..notes import note

    at, size, before = damaged[0]
    after = f", after the frame at {_time_text(float(t_s[before - 1]))}" if before > 0 else ""
    note(f"{path}: {len(damaged)} damaged line(s) that are not {base} frames skipped ({sum(d[1] for d in damaged)} "
         f"bytes: the frames in them are lost; the first at byte {offset + at}{after})", TruncatedLogWarning,
         stacklevel=2)
