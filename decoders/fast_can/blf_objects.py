"""The compiled parser of BLF's objects: the frames of a decompressed container stream as column
arrays (``blf.py`` feeds it the stream, a group of containers at a time).

The object loop (``_objects``) never reassigns an array: a loop that does (an array grown in
place) makes numba count references on every pass, four atomic increments and decrements a
frame, about half the parse's time. When the payload or the big-tick arrays are full, the loop
returns to ``_parse_blf``, which grows them and resumes at the same object."""
from __future__ import annotations

import numba as nb
import numpy as np

from ...models.jit_cache import announce_compiling
from .common import BROKEN, FALLBACK, OK, _alloc

announce_compiling()  # one line on stderr when kernels start compiling (a cold cache)

MAX_PAYLOAD = 255  # a frame's payload bytes, at most (CAN_FD_MESSAGE_64's valid-bytes field is one byte)
GROW_PAYLOAD, GROW_TICKS = 1, 2


@nb.njit(cache=True, inline="always")
def _u16(b, i):
    return np.int64(b[i]) | (np.int64(b[i + 1]) << 8)


@nb.njit(cache=True, inline="always")
def _u32(b, i):
    return np.int64(b[i]) | (np.int64(b[i + 1]) << 8) | (np.int64(b[i + 2]) << 16) | (np.int64(b[i + 3]) << 24)


@nb.njit(cache=True, inline="always")
def _u64(b, i):
    return np.uint64(_u32(b, i)) | (np.uint64(_u32(b, i + 4)) << np.uint64(32))


@nb.njit(cache=True, inline="always")
def _is_lobj(b, i):
    return b[i] == 76 and b[i + 1] == 79 and b[i + 2] == 66 and b[i + 3] == 74  # "LOBJ"


@nb.njit(cache=True, nogil=True)  # runs while the next containers inflate in threads
def _parse_blf(b, start_timestamp, dlc2len):
    """Objects of the concatenated, decompressed container stream ``b``: (status, where it broke,
    frames, where parsing stopped, the columns, the big ticks: ticks, rows, 10 µs flags)."""
    # every object that is a frame (CAN_MESSAGE 1, CAN_MESSAGE2 86, CAN_ERROR_EXT 73, CAN_FD 100/101)
    # is at least 48 bytes (32 of headers + 16 of CAN_MESSAGE): at most this many frames
    n_max = b.size // 48 + 1
    # payload: 8 bytes a frame to start with (classic CAN), doubled when CAN FD frames need more;
    # the rare ticks beyond a double's mantissa likewise
    t, ch, aid, ext, fd, rtr, err, dlc, pay, off = _alloc(n_max, 8 * n_max + 512)
    ticks = np.empty(16, np.uint64)
    big_at = np.empty(16, np.int64)
    big_ten_us = np.empty(16, np.bool_)
    n = n_big = pos = 0
    while True:
        status, broke, n, pos, n_big, grow = _objects(b, start_timestamp, dlc2len, t, ch, aid, ext, fd, rtr, err,
                                                      dlc, pay, off, ticks, big_at, big_ten_us, n, pos, n_big, n_max)
        if grow == GROW_PAYLOAD:
            grown = np.empty(2 * pay.size, np.uint8)
            grown[:off[n]] = pay[:off[n]]
            pay = grown
        elif grow == GROW_TICKS:
            ticks2, at2, ten2 = np.empty(2 * n_big, np.uint64), np.empty(2 * n_big, np.int64), np.empty(2 * n_big, np.bool_)
            ticks2[:n_big], at2[:n_big], ten2[:n_big] = ticks, big_at, big_ten_us
            ticks, big_at, big_ten_us = ticks2, at2, ten2
        else:
            break
    # pos: where parsing stopped (the first byte not consumed: an object the stream cuts, or its end)
    return status, broke, n, pos, (t, ch, aid, ext, fd, rtr, err, dlc, pay, off), (ticks[:n_big], big_at[:n_big],
                                                                              big_ten_us[:n_big])


@nb.njit(cache=True, nogil=True)
def _objects(b, start_timestamp, dlc2len, t, ch, aid, ext, fd, rtr, err, dlc, pay, off, ticks, big_at, big_ten_us,
             n, pos, n_big, n_max):
    """The objects from ``pos`` on, frames written from row ``n``: (status, broke, n, pos, n_big,
    grow); ``grow`` non-zero: the payload or big-tick arrays are full, grow them and call again
    (nothing of the object at ``pos`` was written)."""
    m = b.size
    status = OK
    broke = -1
    while True:
        if off[n] + MAX_PAYLOAD > pay.size:  # room for one more frame's payload
            return status, broke, n, pos, n_big, GROW_PAYLOAD
        if n_big == ticks.size:
            return status, broke, n, pos, n_big, GROW_TICKS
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
        if o + nd > b.size:  # more payload than stream: corrupt sizes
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
    return status, broke, n, pos, n_big, 0
