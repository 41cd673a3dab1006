"""BLF's outer layer: the file header, the log containers (found, checked, grouped) and their
inflation (zlib, in threads). The objects inside the containers are parsed by ``blf.py``."""
from __future__ import annotations

import struct
import zlib

import numpy as np

FILE_HEADER = struct.Struct("<4sLBBBBBBBBQQLL8H8H")
_OBJ_BASE = struct.Struct("<4sHHLL")
# containers are inflated and parsed this many compressed bytes at a time (~6x as many
# decompressed: ~0.5 M classic frames), so a log of any length is read in bounded memory
GROUP_BYTES = 4 << 20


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
    while pos < len(raw):
        base = raw[pos:pos + _OBJ_BASE.size]
        if len(base) < _OBJ_BASE.size:
            broken_at = pos  # a partial object header at the end: the file was cut
            break
        sig, _, _, obj_size, obj_type = _OBJ_BASE.unpack(base)
        end = pos + obj_size + obj_size % 4
        nxt = raw.find(b"LOBJ", pos + 1)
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
    return pool.map(one, bodies)  # every container submitted now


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
