"""BLF's outer layer: the file header, the log containers (found, checked, grouped) and their
inflation (zlib, in threads). The objects inside the containers are parsed by ``blf.py``.

Where a BLF's frames lie, so a second read inflates and parses only what it needs
(``decoders/spans.py``: a long log read in its events' spans): a first read of the whole file
records, for each group of containers (``groups``), the frames' first and last time and what the
group's parse starts from (``GroupStart``: the object the group before cut, carried over, and the
stream offsets) in a ``GroupIndex``; a second read with the same group size (``GroupPlan``) then
starts at any group and parses exactly the bytes the whole read parses there."""
from __future__ import annotations

import itertools
import mmap
import struct
import zlib
from dataclasses import dataclass

import numpy as np

FILE_HEADER = struct.Struct("<4sLBBBBBBBBQQLL8H8H")
_OBJ_BASE = struct.Struct("<4sHHLL")
# containers are inflated and parsed this many compressed bytes at a time (~6x as many
# decompressed: ~0.5 M classic frames), so a log of any length is read in bounded memory
GROUP_BYTES = 4 << 20
# the scan for containers lets a memory-mapped file's pages go every this many bytes: reading a
# header maps the pages around it too (the kernel's fault-around), so the whole file would be resident
SCAN_RELEASE_BYTES = 32 << 20
INFLATE_CHUNK = 8  # containers (about 1 MB inflated) a thread inflates in one task


def systemtime_s(st) -> float:
    """A BLF header's SYSTEMTIME (year, month, weekday, day, hour, minute, second, ms) as a UTC
    timestamp, 0 where it is no date: python-can's ``can.io.blf.systemtime_to_timestamp``, here so
    that reading a BLF does not import python-can (and with it asammdf and pandas)."""
    import datetime

    try:
        return datetime.datetime(st[0], st[1], st[3], st[4], st[5], st[6], st[7] * 1000,
                                 tzinfo=datetime.timezone.utc).timestamp()
    except ValueError:
        return 0


def containers(raw, pos: int):
    """(method, body, end) of each log container, and the damage found: outer objects with a bad
    signature or a size beyond the file are skipped to the next ``LOBJ`` (python-can would stop
    there; a rig engineer wants the intact containers after it). Returns None for a file only
    python-can's reader handles."""
    bodies, skipped, broken_at = [], [], None
    view = memoryview(raw)
    released = 0
    while pos < len(raw):
        if isinstance(raw, mmap.mmap) and pos - released >= SCAN_RELEASE_BYTES:
            cut = pos // mmap.PAGESIZE * mmap.PAGESIZE
            raw.madvise(mmap.MADV_DONTNEED, released, cut - released)
            released = cut
        base = raw[pos:pos + _OBJ_BASE.size]
        if len(base) < _OBJ_BASE.size:
            broken_at = pos  # a partial object header at the end: the file was cut
            break
        sig, _, _, obj_size, obj_type = _OBJ_BASE.unpack(base)
        end = pos + obj_size + obj_size % 4
        # the next object's signature is looked for only in a damaged file: the search reads every
        # byte up to it, so an intact file's scan would page the whole file in (only headers now)
        nxt = raw.find(b"LOBJ", pos + 1) if sig != b"LOBJ" or obj_size < _OBJ_BASE.size or end > len(raw) else -1
        if sig != b"LOBJ":
            skipped.append(pos)
            if not (obj_size >= _OBJ_BASE.size and raw[end:end + 4] == b"LOBJ"):
                # a damaged header whose size does not lead to the next object: skip to that object
                if nxt < 0:
                    broken_at = pos
                    break
                pos = nxt
                continue
        if (obj_size < _OBJ_BASE.size or end > len(raw)) and nxt >= 0:
            # a size beyond the file, yet more objects after it: the object ends where the next begins
            skipped.append(pos)
            obj_size = nxt - pos
        body = view[pos + _OBJ_BASE.size:pos + obj_size]  # a view: the compressed data is not copied
        pos += obj_size + obj_size % 4
        if obj_type != 10:
            continue
        method, size = struct.unpack_from("<H6xL", body) if len(body) >= 12 else (-1, 0)
        if method not in (0, 2):
            return None  # python-can logs and skips: leave odd files to it
        bodies.append((method, body[16:], pos, size))  # size: as the container's header declares it
    return bodies, skipped, broken_at


def groups(bodies: list, group_bytes: int = GROUP_BYTES):
    """The containers in consecutive groups of about ``group_bytes`` stored bytes each."""
    group, size = [], 0
    for b in bodies:
        group.append(b)
        size += len(b[1])
        if size >= group_bytes:
            yield group
            group, size = [], 0
    if group:
        yield group


def concat(pieces: list, out: np.ndarray | None = None) -> np.ndarray:
    """The containers' data as one array (into ``out`` if given, of the right size), each piece
    let go once copied (``b"".join`` would hold the stream twice at its peak)."""
    if out is None:
        out = np.empty(sum(len(x) for x in pieces), np.uint8)
    at = 0
    for i, x in enumerate(pieces):
        out[at:at + len(x)] = np.frombuffer(x, np.uint8)
        at += len(x)
        pieces[i] = None
    return out


def inflate(bodies, pool=None):
    """Decompressed containers in order, each with whether it was damaged: ``(data, damaged)``,
    data None when nothing is readable. zlib releases the GIL, so with a thread pool (``pool``)
    the containers inflate on all cores, and in the background: the result is an iterator whose
    work has been started (``list`` it to wait)."""
    def one(item):
        method, data, _, size = item
        if method == 0:
            return data, False
        try:  # the declared size as the first buffer: one allocation, and most of the work without the GIL
            return zlib.decompress(data, bufsize=min(max(size, 1024), 64 << 20)), False
        except zlib.error:
            pass
        try:
            return zlib.decompressobj().decompress(data), False  # a cut container yields its readable part
        except zlib.error:
            return _salvage(data), True

    if pool is None or len(bodies) < 8:
        return [one(b) for b in bodies]
    # every container submitted now, INFLATE_CHUNK to a task (a task each would cost as much
    # Python, and GIL, per container as a third of its inflating)
    tasks = pool.map(lambda i: [one(b) for b in bodies[i:i + INFLATE_CHUNK]], range(0, len(bodies), INFLATE_CHUNK))
    return itertools.chain.from_iterable(tasks)


def _salvage(data: bytes, piece: int = 1024) -> bytes | None:
    """What a damaged zlib container gives before the damage: fed in small pieces, the output
    up to the piece that fails is kept (the parser resumes at the next object after it)."""
    d, out = zlib.decompressobj(), []
    for i in range(0, len(data), piece):
        try:
            out.append(d.decompress(data[i:i + piece]))
        except zlib.error:
            break
    got = b"".join(out)
    return got or None


@dataclass(frozen=True)
class GroupStart:
    """What parsing a group starts from: the bytes of the object the group before cut (and their
    offset in the decompressed stream), the stream offset of the group's first container, and
    whether damage was found before it (a damaged stream's frames are checked for plausible times)."""
    carry: bytes
    carry_at: int
    at: int
    damaged: bool


@dataclass(frozen=True)
class GroupPlan:
    """The groups a read takes (indices into the file's groups of ``group_bytes``, in order) and
    where each one's parse starts."""
    group_bytes: int
    groups: tuple[int, ...]
    starts: tuple[GroupStart, ...]


class GroupIndex:
    """Filled by a read of the whole file (``blf_batches(..., index=)``): per group its start and
    the (first, last) time of its frames (NaN: none); ``complete`` once the last group is read
    (a file python-can reads, or a read stopped early, leaves it incomplete: no plan then)."""

    def __init__(self, group_bytes: int):
        self.group_bytes = group_bytes
        self.starts: list[GroupStart] = []
        self.first_s: list[float] = []
        self.last_s: list[float] = []
        self.complete = False

    def add(self, start: GroupStart, t_s: np.ndarray) -> None:
        t = t_s[np.isfinite(t_s)]
        self.starts.append(start)
        self.first_s.append(float(t.min()) if t.size else np.nan)
        self.last_s.append(float(t.max()) if t.size else np.nan)

    def plan(self, bounds_s: np.ndarray) -> GroupPlan | None:
        """The groups holding a frame in one of the spans ``bounds_s`` (flat, sorted: from0, to0,
        from1, ...; each [from, to)), or None when the index is incomplete (read the whole file).
        A group overlaps a span when its first time is before the span's end and its last at or
        after its start (min and max of its frames: a group's times need not be sorted)."""
        if not self.complete:
            return None
        first, last = np.asarray(self.first_s), np.asarray(self.last_s)
        lo, hi = bounds_s[0::2], bounds_s[1::2]
        # the first span ending after the group's first frame: the group overlaps it or none
        k = np.searchsorted(hi, np.nan_to_num(first, nan=np.inf), side="right")
        hit = (k < lo.size) & (np.nan_to_num(last, nan=-np.inf) >= lo[np.minimum(k, lo.size - 1)])
        picked = tuple(np.flatnonzero(hit & np.isfinite(first)).tolist())
        return GroupPlan(self.group_bytes, picked, tuple(self.starts[i] for i in picked))
