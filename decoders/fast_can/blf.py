"""Vector BLF: the container stream decompressed (in threads), objects parsed by a compiled kernel."""
from __future__ import annotations

import struct
import zlib
from decimal import Decimal
from pathlib import Path

import numba as nb
import numpy as np

from .common import _DLC2LEN, BROKEN, FALLBACK, OK, _alloc, _finish, _int_channels

@nb.njit(cache=True)
def _u16(b, i):
    return np.int64(b[i]) | (np.int64(b[i + 1]) << 8)


@nb.njit(cache=True)
def _u32(b, i):
    return np.int64(b[i]) | (np.int64(b[i + 1]) << 8) | (np.int64(b[i + 2]) << 16) | (np.int64(b[i + 3]) << 24)


@nb.njit(cache=True)
def _u64(b, i):
    return np.uint64(_u32(b, i)) | (np.uint64(_u32(b, i + 4)) << np.uint64(32))


@nb.njit(cache=True)
def _is_lobj(b, i):
    return b[i] == 76 and b[i + 1] == 79 and b[i + 2] == 66 and b[i + 3] == 74  # "LOBJ"


@nb.njit(cache=True)
def _parse_blf(b, start_timestamp, dlc2len):
    """Objects of the concatenated, decompressed container stream ``b``."""
    n_max = b.size // 32 + 1
    t, ch, aid, ext, fd, rtr, err, dlc, pay, off = _alloc(n_max, b.size + 512)  # margin: one frame
    ticks = np.empty(n_max, np.uint64)
    big_at = np.empty(n_max, np.int64)
    big_ten_us = np.empty(n_max, np.bool_)
    n_big = 0
    n = 0
    pos = 0
    m = b.size
    status = OK
    broke = -1
    while True:
        found = -1
        for k in range(pos, min(pos + 5, m - 3)):
            if _is_lobj(b, k):
                found = k
                break
        if found < 0:
            if pos + 8 > m:
                break
            status = BROKEN
            broke = pos
            break
        pos = found
        if pos + 16 > m:
            break
        header_size = _u16(b, pos + 4)
        header_version = _u16(b, pos + 6)
        obj_size = _u32(b, pos + 8)
        obj_type = _u32(b, pos + 12)
        next_pos = pos + obj_size
        if obj_size < 32:  # a corrupt size: python-can would spin on it forever
            status = BROKEN
            broke = pos
            break
        if next_pos > m:
            break  # continues beyond the readable stream
        p = pos + 16
        if header_version == 1:
            flags = _u32(b, p)
            ts = _u64(b, p + 8)
            p += 16
        elif header_version == 2:
            flags = _u32(b, p)
            ts = _u64(b, p + 8)
            p += 24
        else:
            pos = next_pos
            continue
        tsf = np.float64(ts)
        # exact only while the tick count fits a double's mantissa; others are redone in Python
        stamp = (tsf / 1e5 if flags == 1 else tsf / 1e9) + start_timestamp
        big = ts > np.uint64(9007199254740992)
        o = off[n]
        if obj_type == 1 or obj_type == 86 or obj_type == 73:
            # CAN_MESSAGE(2) and CAN_ERROR_EXT: the same fields at other offsets
            is_err = obj_type == 73
            size, at_dlc, at_id, at_data = (32, 10, 16, 24) if is_err else (16, 3, 4, 8)
            if p + size > m:
                break
            d = b[p + at_dlc]
            cid = _u32(b, p + at_id)
            nd = min(np.int64(d), 8)
            ch[n] = _u16(b, p) - 1
            rtr[n] = (not is_err) and (b[p + 2] & 0x80) != 0
            fd[n] = False
            err[n] = is_err
            dlc[n] = d
            for j in range(nd):
                pay[o + j] = b[p + at_data + j]
        elif obj_type == 100:  # CAN_FD_MESSAGE
            if p + 84 > m:
                break
            cid = _u32(b, p + 4)
            fdf = b[p + 13]
            nd = min(np.int64(b[p + 14]), 64)
            ch[n] = _u16(b, p) - 1
            rtr[n] = (b[p + 2] & 0x80) != 0
            fd[n] = (fdf & 1) != 0
            err[n] = False
            dlc[n] = dlc2len[b[p + 3]] if b[p + 3] < 16 else 64  # python-can's dlc2len
            for j in range(nd):
                pay[o + j] = b[p + 20 + j]
        elif obj_type == 101:  # CAN_FD_MESSAGE_64
            if p + 40 > m:
                break
            valid = np.int64(b[p + 2])
            cid = _u32(b, p + 4)
            fdf = _u32(b, p + 12)
            ext_off = np.int64(b[p + 35])
            limit = (ext_off if ext_off != 0 else obj_size) - header_size - 40
            avail = min(valid, limit)
            ch[n] = np.int64(b[p]) - 1
            rtr[n] = (fdf & 0x0010) != 0
            fd[n] = (fdf & 0x1000) != 0
            err[n] = False
            dlc[n] = dlc2len[b[p + 1]] if b[p + 1] < 16 else 64
            nd = valid
            for j in range(nd):
                q = p + 40 + j
                pay[o + j] = b[q] if (j < avail and q < m) else 0
        else:
            pos = next_pos
            continue
        if o + nd > b.size:  # more payload than stream: corrupt sizes (the write above fit the margin)
            status = FALLBACK
            break
        t[n] = stamp
        if big:
            ticks[n_big] = ts
            big_at[n_big] = n
            big_ten_us[n_big] = flags == 1
            n_big += 1
        aid[n] = np.uint32(cid & 0x1FFFFFFF)
        ext[n] = (cid & 0x80000000) != 0
        off[n + 1] = o if rtr[n] else o + nd  # can.Message drops a remote frame's data
        n += 1
        if n >= n_max:
            status = FALLBACK
            break
        pos = next_pos
    return status, broke, n, (t, ch, aid, ext, fd, rtr, err, dlc, pay, off), (ticks[:n_big], big_at[:n_big],
                                                                         big_ten_us[:n_big])


_FILE_HEADER = struct.Struct("<4sLBBBBBBBBQQLL8H8H")
_OBJ_BASE = struct.Struct("<4sHHLL")


def _blf(raw: bytes, path: Path):
    from can.io.blf import systemtime_to_timestamp

    if len(raw) < _FILE_HEADER.size:
        return None
    head = _FILE_HEADER.unpack_from(raw)
    if head[0] != b"LOGG":
        return None
    start = systemtime_to_timestamp(head[14:22])
    pos = head[1]
    bodies = []  # (method, compressed bytes) of each container, decompressed below in threads
    outer_broken = None
    while pos < len(raw):
        base = raw[pos:pos + _OBJ_BASE.size]
        if len(base) < _OBJ_BASE.size:
            outer_broken = pos  # python-can raises on a partial object header
            break
        sig, _, _, obj_size, obj_type = _OBJ_BASE.unpack(base)
        if sig != b"LOBJ":
            outer_broken = pos
            break
        body = raw[pos + _OBJ_BASE.size:pos + obj_size]
        pos += obj_size + obj_size % 4
        if obj_type != 10:
            continue
        method = struct.unpack_from("<H", body)[0] if len(body) >= 2 else -1
        if method not in (0, 2):
            return None  # python-can logs and skips: leave odd files to it
        bodies.append((method, body[16:], pos))
    parts = _inflate(bodies)
    if len(parts) < len(bodies):
        outer_broken = bodies[len(parts)][2]
    stream = np.frombuffer(b"".join(parts), np.uint8)
    status, broke, n, cols, (ticks, big_at, ten_us) = _parse_blf(stream, start, _DLC2LEN)
    if status == FALLBACK or (outer_broken is not None and n == 0):
        return None
    for tick, i, ten in zip(ticks.tolist(), big_at.tolist(), ten_us.tolist(), strict=True):
        cols[0][i] = float(Decimal(tick) * (Decimal("1e-5") if ten else Decimal("1e-9"))) + start
    ch = cols[1][:n]
    codes, names = _int_channels(ch)
    why = None
    if status == BROKEN:
        why = f"no object header at byte {broke} of the decompressed stream"
    elif outer_broken is not None:
        why = f"unreadable object at byte {outer_broken} of the file"
    elif head[10] > len(raw):
        why = f"the header declares {head[10]} bytes but the file has {len(raw)}"
    return _finish(n, cols, codes, names, incomplete=why)


def _inflate(bodies) -> list[bytes]:
    """Decompressed containers in order, up to the first that is not valid zlib. zlib releases
    the GIL, so a thread pool inflates containers on all cores."""
    from concurrent.futures import ThreadPoolExecutor

    def one(item):
        method, data, _ = item
        if method == 0:
            return data
        try:
            return zlib.decompressobj().decompress(data)  # a cut container yields its readable part
        except zlib.error:
            return None

    if len(bodies) < 8:
        out = [one(b) for b in bodies]
    else:
        with ThreadPoolExecutor() as pool:
            out = list(pool.map(one, bodies, chunksize=16))
    good = []
    for part in out:
        if part is None:
            break
        good.append(part)
    return good
