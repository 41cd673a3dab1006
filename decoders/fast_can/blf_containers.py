"""BLF's outer layer: the file header, the log containers (found, checked, grouped) and their
inflation (zlib, in threads). The objects inside the containers are parsed by ``blf.py``.

Where a BLF's frames lie, so a second read inflates and parses only what it needs
(``decoders/spans.py``: a long log read in its events' spans): a first read of the whole file
records, for each group of containers (``groups``), the frames' first and last time and what the
group's parse starts from (``GroupStart``: the object the group before cut, carried over, and the
stream offsets) in a ``GroupIndex``; a second read with the same group size (``GroupPlan``) then
starts at any group and parses exactly the bytes the whole read parses there."""
from __future__ import annotations

import ctypes
import ctypes.util
import functools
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
RESERVE = 1 << 20  # bytes before a group's stream in its ``DirectGroup`` buffer: the object carried over


def declared_frames(path) -> int | None:
    """The object count a BLF's file header declares (its frames and the few other objects), or
    None where the file has no BLF header (cut, or not a BLF): what decides whether a log is long
    before it is read (``replay.logs.is_long``)."""
    with open(path, "rb") as fh:
        raw = fh.read(FILE_HEADER.size)
    try:
        head = FILE_HEADER.unpack_from(raw)
    except struct.error:
        return None
    return int(head[12]) if head[0] == b"LOGG" else None


def systemtime_s(st) -> float:
    """A BLF header's SYSTEMTIME (year, month, weekday, day, hour, minute, second, ms) as a UTC
    timestamp, 0 where it is no date: python-can's ``can.io.blf.systemtime_to_timestamp``, here so
    that reading a BLF does not import python-can (and with it asammdf and pandas)."""
    import datetime

    try:
        return datetime.datetime(st[0], st[1], st[3], st[4], st[5], st[6], st[7] * 1000,
                                 tzinfo=datetime.timezone.utc).timestamp()
    except ValueError:
        return 0.0  # a float as a date's is (the compiled parsers take it: an int would compile them again)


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


MAX_INFLATED = 64 << 20  # a container inflates to what it declares, and never beyond this (python-can writes 128 KiB)
INFLATE_MARGIN = 1 << 20  # ... give or take this much (or twice what it declares)


def _inflate_one(item):
    """One container's data and whether it was damaged (``inflate``): inflated to at most its
    declared size and a margin (a writer's size off by a little is read whole, as python-can reads
    it), and ``MAX_INFLATED``: a container that would inflate beyond (a compression bomb: 1000:1)
    is cut there and counted damaged, never allocated whole."""
    method, data, _, size = item
    if method == 0:
        return data, False
    cap = min(max(2 * size, size + INFLATE_MARGIN), MAX_INFLATED)
    d = zlib.decompressobj()
    try:  # one call, most of the work without the GIL; a cut container yields its readable part
        out = d.decompress(data, cap)
    except zlib.error:
        return _salvage(data), True
    return out, bool(d.unconsumed_tail) and len(out) >= cap


def inflate(bodies, pool=None):
    """Decompressed containers in order, each with whether it was damaged: ``(data, damaged)``,
    data None when nothing is readable. zlib releases the GIL, so with a thread pool (``pool``)
    the containers inflate on all cores, and in the background: the result is an iterator whose
    work has been started (``list`` it to wait)."""
    if pool is None or len(bodies) < 8:
        return [_inflate_one(b) for b in bodies]
    # every container submitted now, INFLATE_CHUNK to a task (a task each would cost as much
    # Python, and GIL, per container as a third of its inflating)
    tasks = pool.map(lambda i: [_inflate_one(b) for b in bodies[i:i + INFLATE_CHUNK]],
                     range(0, len(bodies), INFLATE_CHUNK))
    return itertools.chain.from_iterable(tasks)


@functools.cache
def _uncompress():
    """libz's ``uncompress`` (the library Python's zlib module wraps), None where it cannot be loaded."""
    name = ctypes.util.find_library("z")
    try:
        lib = ctypes.CDLL(name) if name else None
    except OSError:
        return None
    f = getattr(lib, "uncompress", None)
    if f is None:
        return None
    f.argtypes = [ctypes.c_void_p, ctypes.POINTER(ctypes.c_ulong), ctypes.c_void_p, ctypes.c_ulong]
    f.restype = ctypes.c_int
    return f


class DirectGroup:
    """A group's containers inflated by libz straight into one buffer, each at its place in the
    group's stream, after ``RESERVE`` bytes kept for the object the group before cut (``blf.py``
    puts it there): no bytes object per container and no copy joining them (the floor's "one copy").
    In threads, like ``inflate`` (ctypes calls release the GIL). ``intact`` (waits) says whether
    every container inflated to exactly the size its header declares; if not, ``parts`` gives what
    ``inflate`` gives (those containers inflated again the way it does)."""

    def __init__(self, bodies: list, pool, buffer: np.ndarray | None, sizes: list[int]):
        self.bodies, self.size = bodies, sum(sizes)
        need = RESERVE + self.size
        self.buffer = buffer if buffer is not None and buffer.size >= need else np.empty(int(need * 1.1), np.uint8)
        starts = np.cumsum([RESERVE] + sizes[:-1]).tolist()
        jobs = list(zip(bodies, starts, sizes, strict=True))
        fn, base = _uncompress(), self.buffer.ctypes.data

        def one(job) -> bool:
            (method, data, _, _), at, size = job
            src = np.frombuffer(data, np.uint8)
            if method == 0:
                self.buffer[at:at + size] = src
                return True
            got = ctypes.c_ulong(size)
            return fn(base + at, ctypes.byref(got), src.ctypes.data, src.size) == 0 and got.value == size

        self.starts, self.sizes = starts, sizes
        self.ok = pool.map(lambda i: [one(j) for j in jobs[i:i + INFLATE_CHUNK]], range(0, len(jobs), INFLATE_CHUNK))

    @classmethod
    def start(cls, bodies: list, pool, buffer: np.ndarray | None):
        """The group inflating into ``buffer`` (or a new one), or None when a container is of
        another kind or declares sizes no intact container has (``inflate`` then reads it)."""
        if not bodies or pool is None or _uncompress() is None:
            return None
        sizes = [len(data) if method == 0 else size for method, data, _, size in bodies]
        stored = sum(len(data) for _, data, _, _ in bodies)
        if any(m not in (0, 2) for m, _, _, _ in bodies) or min(sizes) <= 0 or max(sizes) > 64 << 20 \
                or sum(sizes) > 64 * stored + (1 << 20):
            return None
        return cls(bodies, pool, buffer, sizes)

    def intact(self) -> bool:
        """Whether every container of the group inflated whole (waits for the threads)."""
        if not isinstance(self.ok, list):
            self.ok = [x for chunk in self.ok for x in chunk]
        return all(self.ok)

    def parts(self) -> list:
        """What ``inflate`` gives: the containers' bytes (those that inflated here copied out of the
        buffer, the others inflated again the way it does) and whether each was damaged."""
        self.intact()
        return [(bytes(self.buffer[at:at + size]), False) if ok else _inflate_one(b)
                for b, at, size, ok in zip(self.bodies, self.starts, self.sizes, self.ok, strict=True)]


def _salvage(data: bytes, piece: int = 1024) -> bytes | None:
    """What a damaged zlib container gives before the damage: fed in small pieces, the output
    up to the piece that fails is kept (the parser resumes at the next object after it), at most
    ``MAX_INFLATED`` bytes of it."""
    d, out, n = zlib.decompressobj(), [], 0
    for i in range(0, len(data), piece):
        try:
            out.append(d.decompress(data[i:i + piece], MAX_INFLATED - n))
        except zlib.error:
            break
        n += len(out[-1])
        if n >= MAX_INFLATED or d.unconsumed_tail:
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
        """Records one group's start and the first and last finite time of its frames, ``t_s`` in
        seconds (NaN when it has none)."""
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
