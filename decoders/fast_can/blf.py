"""Vector BLF: the container stream decompressed (in threads), objects parsed by a compiled kernel."""
from __future__ import annotations

import struct
import zlib
from decimal import Decimal
from pathlib import Path

import numba as nb
import numpy as np

from ...models.jit_cache import announce_compiling
from .common import _DLC2LEN, BROKEN, FALLBACK, OK, RawFrames, _alloc, _finish, _int_channels

announce_compiling()  # one line on stderr when kernels start compiling (a cold cache)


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
    # every object that is a frame (CAN_MESSAGE 1, CAN_MESSAGE2 86, CAN_ERROR_EXT 73, CAN_FD 100/101)
    # is at least 48 bytes (32 of headers + 16 of CAN_MESSAGE): at most this many frames
    n_max = b.size // 48 + 1
    # payload: 8 bytes a frame to start with (classic CAN), doubled when CAN FD frames need more;
    # the rare ticks beyond a double's mantissa likewise
    t, ch, aid, ext, fd, rtr, err, dlc, pay, off = _alloc(n_max, 8 * n_max + 512)
    ticks = np.empty(16, np.uint64)
    big_at = np.empty(16, np.int64)
    big_ten_us = np.empty(16, np.bool_)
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
        if o + 64 > pay.size:  # room for one more frame's payload (at most 64 bytes)
            grown = np.empty(2 * pay.size, np.uint8)
            grown[:o] = pay[:o]
            pay = grown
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
        if o + nd > b.size:  # more payload than stream: corrupt sizes
            status = FALLBACK
            break
        t[n] = stamp
        if big and n_big == ticks.size:
            ticks2, at2, ten2 = np.empty(2 * n_big, np.uint64), np.empty(2 * n_big, np.int64), np.empty(2 * n_big, np.bool_)
            ticks2[:n_big], at2[:n_big], ten2[:n_big] = ticks, big_at, big_ten_us
            ticks, big_at, big_ten_us = ticks2, at2, ten2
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


def _containers(raw: bytes, pos: int):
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
        method = struct.unpack_from("<H", body)[0] if len(body) >= 2 else -1
        if method not in (0, 2):
            return None  # python-can logs and skips: leave odd files to it
        bodies.append((method, body[16:], pos))
    return bodies, skipped, broken_at


def _concat(pieces: list) -> np.ndarray:
    """The containers' data as one array, each piece let go once copied (``b"".join`` would hold
    the stream twice at its peak: ~0.5 GB more for 10 M frames)."""
    out = np.empty(sum(len(x) for x in pieces), np.uint8)  # pages become resident as they are written
    at = 0
    for i, x in enumerate(pieces):
        out[at:at + len(x)] = np.frombuffer(x, np.uint8)
        at += len(x)
        pieces[i] = None
    return out


def _parse_stream(stream: np.ndarray, start: float, parts: list, resync: list, at: int) -> int:
    """The compiled parser over one stretch of the decompressed stream; where the stretch breaks
    (objects cut in two by a lost container, garbage from a damaged one) it resumes at the next
    ``LOBJ``. Appends each run's (n, columns, big ticks) to ``parts`` and the byte offsets (from
    ``at``) where it resynchronised to ``resync``; returns the last run's status."""
    off = 0
    while True:
        status, broke, n, cols, bigs = _parse_blf(stream[off:], start, _DLC2LEN)
        parts.append((n, cols, bigs))
        if status != BROKEN:
            return status
        nxt = bytes(stream[off + broke + 1:]).find(b"LOBJ")
        if nxt < 0:
            return OK
        resync.append(at + off + broke)
        off += broke + 1 + nxt


def _join(parts):
    """One set of columns from several parser runs (payload offsets and big-tick rows shifted)."""
    n_all = sum(n for n, _, _ in parts)
    cols, base_rows, base_bytes, off = [[] for _ in range(9)], 0, 0, [np.zeros(1, np.int64)]
    ticks, big_at, ten = [], [], []
    for n, c, (tk, at, tn) in parts:
        for k in range(8):
            cols[k].append(c[k][:n])
        cols[8].append(c[8][:c[9][n]])
        off.append(c[9][1:n + 1] + base_bytes)
        ticks.append(tk), big_at.append(at + base_rows), ten.append(tn)
        base_rows += n
        base_bytes += int(c[9][n])
    joined = tuple(np.concatenate(x) for x in cols) + (np.concatenate(off),)
    return n_all, joined, (np.concatenate(ticks), np.concatenate(big_at), np.concatenate(ten))


def _blf(raw: bytes, path: Path):
    from can.io.blf import systemtime_to_timestamp

    if len(raw) < _FILE_HEADER.size:
        return None
    head = _FILE_HEADER.unpack_from(raw)
    if head[0] != b"LOGG":
        return None
    start = systemtime_to_timestamp(head[14:22])
    found = _containers(raw, head[1])
    if found is None:
        return None
    bodies, skipped, outer_broken = found
    parts = _inflate(bodies)
    bad_zlib = [b[2] for b, (_, damaged) in zip(bodies, parts, strict=True) if damaged]
    # stretches of the stream: runs of intact containers, each damaged container on its own
    # (its garbage must not swallow the intact containers after it)
    stretches, run = [], []
    for i, (data, damaged) in enumerate(parts):
        parts[i] = None  # each container's data lives on only in its stretch
        if damaged:
            stretches += [_concat(run)] * bool(run) + [np.frombuffer(data or b"", np.uint8)]
            run = []
        elif data:
            run.append(data)
    stretches += [_concat(run)] * bool(run) or [np.zeros(0, np.uint8)]
    del parts, run
    runs, resync, at, status = [], [], 0, OK
    stretches.reverse()
    while stretches:  # each stretch let go once parsed
        chunk = stretches.pop()
        status = _parse_stream(chunk, start, runs, resync, at)
        if status == FALLBACK:
            return None
        at += len(chunk)
        del chunk  # the stream is not needed past its parse
    n, cols, (ticks, big_at, ten_us) = runs[0] if len(runs) == 1 else _join(runs)
    if outer_broken is not None and n == 0:
        return None
    for tick, i, ten in zip(ticks.tolist(), big_at.tolist(), ten_us.tolist(), strict=True):
        cols[0][i] = float(Decimal(tick) * (Decimal("1e-5") if ten else Decimal("1e-9"))) + start
    damage_found = bool(skipped or bad_zlib or resync)
    codes, names = _int_channels(cols[1][:n])
    damage = [f"damaged object header at byte {b} of the file (read up to the next object)" for b in skipped]
    damage += [f"corrupt container ending at byte {b} of the file (skipped)" for b in bad_zlib]
    damage += [f"broken object at byte {b} of the decompressed stream (skipped to the next object)" for b in resync]
    if outer_broken is not None:
        damage.append(f"unreadable object at byte {outer_broken} of the file")
    elif head[10] > len(raw):
        damage.append(f"the header declares {head[10]} bytes but the file has {len(raw)}")
    frames = _finish(n, cols, codes, names, incomplete="; ".join(damage) or None)
    if damage_found:
        frames = _plausible(frames, start, systemtime_to_timestamp(head[22:30]))
    return frames


def _plausible(frames, start_s: float, stop_s: float):
    """After damage, frames whose timestamp lies outside the file's own start..stop (from its
    header, 1 s margin) are garbage inflated from a corrupt container: dropped, and said so."""
    if not stop_s > start_s:
        return frames
    keep = (frames.t_s >= start_s - 1.0) & (frames.t_s <= stop_s + 1.0)
    if keep.all():
        return frames
    idx = np.flatnonzero(keep)
    lo, hi = frames.offsets[idx], frames.offsets[idx + 1]
    pay = np.concatenate([frames.payload[a:b] for a, b in zip(lo, hi, strict=True)]) if idx.size else frames.payload[:0]
    off = np.concatenate([[0], np.cumsum(hi - lo)]).astype(np.int64)
    why = f"{frames.incomplete}; {int((~keep).sum())} frames with timestamps outside the file's start and stop dropped"
    return RawFrames(frames.t_s[idx], frames.channel_code[idx], frames.channel_names, frames.arbitration_id[idx],
                     frames.is_extended_id[idx], frames.is_fd[idx], frames.is_remote_frame[idx],
                     frames.is_error_frame[idx], frames.dlc[idx], pay, off, why)


def _inflate(bodies) -> list[tuple[bytes | None, bool]]:
    """Decompressed containers in order, each with whether it was damaged. zlib releases the
    GIL, so a thread pool inflates containers on all cores."""
    from concurrent.futures import ThreadPoolExecutor

    def one(item):
        method, data, _ = item
        if method == 0:
            return data, False
        try:
            return zlib.decompressobj().decompress(data), False  # a cut container yields its readable part
        except zlib.error:
            return _salvage(data), True

    if len(bodies) < 8:
        out = [one(b) for b in bodies]
    else:
        with ThreadPoolExecutor() as pool:
            out = list(pool.map(one, bodies, chunksize=16))
    return out  # (data, damaged): the readable prefix of a container that is not valid zlib (None: nothing)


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
