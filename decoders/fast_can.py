"""Compiled frame readers for the three formats rig logs come in most: BLF, ASC, candump.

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
import re
import struct
import zlib
from dataclasses import dataclass
from decimal import Decimal
from pathlib import Path

import numba as nb
import numpy as np

OK, FALLBACK, BROKEN = 0, 1, 2

_DLC2LEN = np.array([0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64], np.int64)
_POW10 = np.array([10.0 ** k for k in range(23)])


@dataclass(frozen=True)
class RawFrames:
    """Column arrays of one log; ``payload[offsets[i]:offsets[i+1]]`` is frame i's data."""

    t_s: np.ndarray
    channel_code: np.ndarray  # index into channel_names
    channel_names: tuple[str | None, ...]
    arbitration_id: np.ndarray
    is_extended_id: np.ndarray
    is_fd: np.ndarray
    is_remote_frame: np.ndarray
    is_error_frame: np.ndarray
    dlc: np.ndarray
    payload: np.ndarray
    offsets: np.ndarray
    incomplete: str | None = None  # why the log is known to break off, if it does


@nb.njit(cache=True)
def _alloc(n_frames, n_bytes):
    return (np.empty(n_frames, np.float64), np.empty(n_frames, np.int64), np.empty(n_frames, np.uint32),
            np.empty(n_frames, np.bool_), np.empty(n_frames, np.bool_), np.empty(n_frames, np.bool_),
            np.empty(n_frames, np.bool_), np.empty(n_frames, np.uint8), np.empty(n_bytes, np.uint8),
            np.zeros(n_frames + 1, np.int64))


# ----------------------------------------------------------------------------- BLF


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
    for tick, i, ten in zip(ticks.tolist(), big_at.tolist(), ten_us.tolist()):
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


def _int_channels(ch: np.ndarray):
    values, codes = np.unique(ch, return_inverse=True)
    return codes, tuple(str(int(v)) for v in values)


def _finish(n, cols, codes, names, *, incomplete=None) -> RawFrames:
    t, _, aid, ext, fd, rtr, err, dlc, pay, off = cols
    return RawFrames(t[:n], codes, names, aid[:n], ext[:n], fd[:n], rtr[:n], err[:n], dlc[:n],
                     pay[:off[n]], off[:n + 1], incomplete)


# ----------------------------------------------------------------------------- text helpers


@nb.njit(cache=True)
def _ws(c):
    return c == 32 or c == 9 or c == 13 or c == 11 or c == 12


@nb.njit(cache=True)
def _hexval(c):
    if 48 <= c <= 57:
        return c - 48
    if 65 <= c <= 70:
        return c - 55
    if 97 <= c <= 102:
        return c - 87
    return -1


@nb.njit(cache=True)
def _float(b, i, j, pow10):
    """Python float() of b[i:j] for plain decimals 'ddd.ddd'; returns (ok, value)."""
    mant = np.int64(0)
    frac = -1
    digits = 0
    for k in range(i, j):
        c = b[k]
        if 48 <= c <= 57:
            mant = mant * 10 + (c - 48)
            digits += 1
            if frac >= 0:
                frac += 1
            if digits > 18:
                return False, 0.0
        elif c == 46 and frac < 0:
            frac = 0
        else:
            return False, 0.0
    if digits == 0 or mant > 9007199254740992 or frac > 22:
        return False, 0.0
    if frac <= 0:
        return True, np.float64(mant)
    return True, np.float64(mant) / pow10[frac]


@nb.njit(cache=True)
def _hex(b, i, j):
    if j <= i or j - i > 8:
        return -1
    v = np.int64(0)
    for k in range(i, j):
        h = _hexval(b[k])
        if h < 0:
            return -1
        v = v * 16 + h
    return v


@nb.njit(cache=True)
def _tokens(b, i, j, starts, ends):
    """Split b[i:j] on whitespace into at most len(starts) tokens; returns the count (len+1 if more)."""
    n = 0
    k = i
    while k < j:
        while k < j and _ws(b[k]):
            k += 1
        if k >= j:
            break
        if n == starts.size:
            return n + 1
        starts[n] = k
        while k < j and not _ws(b[k]):
            k += 1
        ends[n] = k
        n += 1
    return n


@nb.njit(cache=True)
def _lower_eq(b, i, j, word):
    if j - i != word.size:
        return False
    for k in range(word.size):
        c = b[i + k]
        if 65 <= c <= 90:
            c += 32
        if c != word[k]:
            return False
    return True


# ----------------------------------------------------------------------------- ASC

_RX = np.frombuffer(b"rx", np.uint8)
_TX = np.frombuffer(b"tx", np.uint8)


@nb.njit(cache=True)
def _parse_asc(b, begin, pow10, dlc2len, rx, tx):
    """Classic data frames ``t ch id[x] Rx|Tx d dlc bytes...``; other lines' spans go back to
    Python (which checks them against python-can's own message pattern). Status FALLBACK: a
    line only python-can's reader handles (the arrays are then unused)."""
    n_lines = 1
    for k in range(begin, b.size):
        if b[k] == 10:
            n_lines += 1
    t, ch, aid, ext, fd, rtr, err, dlc, pay, off = _alloc(n_lines, n_lines * 8)
    other = np.empty((n_lines, 2), np.int64)
    n_other = 0
    starts = np.empty(16, np.int64)
    ends = np.empty(16, np.int64)
    status = OK
    n = 0
    i = begin
    while i < b.size:
        j = i
        while j < b.size and b[j] != 10:
            j += 1
        nt = _tokens(b, i, j, starts, ends)
        line_start, line_end = i, j
        i = j + 1
        if nt == 0:
            continue
        ok, stamp = _float(b, starts[0], ends[0], pow10) if nt >= 1 else (False, 0.0)
        chn = -1
        if nt >= 2:
            chn = 0
            for k in range(starts[1], ends[1]):
                c = b[k]
                if c < 48 or c > 57 or chn > 100000:
                    chn = -1
                    break
                chn = chn * 10 + (c - 48)
        if (not ok) or chn < 0 or nt < 6 or not (_lower_eq(b, starts[3], ends[3], rx)
                                                 or _lower_eq(b, starts[3], ends[3], tx)):
            other[n_other, 0] = line_start
            other[n_other, 1] = line_end
            n_other += 1
            continue
        s, e = starts[2], ends[2]
        extended = e - s > 1 and (b[e - 1] == 120 or b[e - 1] == 88)
        cid = _hex(b, s, e - 1 if extended else e)
        c5 = b[starts[4]]
        if cid < 0 or c5 == 114 or c5 == 82:  # remote frames and odd ids: python-can's reader
            status = FALLBACK
            break
        d = _hex(b, starts[5], ends[5])
        if d < 0 or d > 15:
            status = FALLBACK
            break
        length = dlc2len[d]
        want = min(length, 8)
        o = off[n]
        got = 0
        k = ends[5]
        while got < want:
            while k < line_end and _ws(b[k]):
                k += 1
            if k >= line_end:
                break
            q = k
            while q < line_end and not _ws(b[q]):
                q += 1
            v = _hex(b, k, q)
            if v < 0 or v > 255:
                status = FALLBACK
                break
            pay[o + got] = v
            got += 1
            k = q
        if status != OK:
            break
        t[n] = stamp
        ch[n] = chn - 1
        aid[n] = cid
        ext[n] = extended
        fd[n] = False
        rtr[n] = False
        err[n] = False
        dlc[n] = length
        off[n + 1] = o + got
        n += 1
    return status, n, t, ch, aid, ext, fd, rtr, err, dlc, pay, off, other, n_other


def _asc_header_end(text: bytes) -> tuple[int, bool] | None:
    """Byte offset after the line python-can's ``_extract_header`` consumes last, and whether
    the base is hex (the only base parsed here)."""
    pos = 0
    hexbase = True
    while pos < len(text):
        nl = text.find(b"\n", pos)
        end = len(text) if nl < 0 else nl + 1
        line = text[pos:end].decode("utf-8", "replace").strip()
        pos = end
        if re.match(r"date\s+\w+\s+(?P<datetime_string>.+)", line, re.IGNORECASE):
            continue
        if m := re.match(r"base\s+(?P<base>hex|dec)", line, re.IGNORECASE):
            hexbase = m.group("base") == "hex"
            continue
        if line.startswith("//"):
            continue
        return pos, hexbase
    return pos, hexbase


def _asc(raw: bytes, path: Path):
    from can.io.asc import ASC_MESSAGE_REGEX

    begin, hexbase = _asc_header_end(raw)
    if not hexbase:
        return None
    b = np.frombuffer(raw, np.uint8)
    status, n, *rest = _parse_asc(b, begin, _POW10, _DLC2LEN, _RX, _TX)
    cols, other, n_other = rest[:-2], rest[-2], rest[-1]
    if status != OK:
        return None
    for s, e in other[:n_other]:
        line = raw[s:e].decode("utf-8", "replace").strip()
        if ASC_MESSAGE_REGEX.match(line) and not re.match(r"^\d+\.\d+\s+Start of measurement", line):
            return None  # a frame kind parsed only by python-can (error, remote, CAN FD)
    codes, names = _int_channels(cols[1][:n])
    return _finish(n, cols, codes, names)


# ----------------------------------------------------------------------------- candump


@nb.njit(cache=True)
def _parse_candump(b, pow10):
    n_lines = 1
    for k in range(b.size):
        if b[k] == 10:
            n_lines += 1
    t, ch, aid, ext, fd, rtr, err, dlc, pay, off = _alloc(n_lines, n_lines * 64)
    starts = np.empty(4, np.int64)
    ends = np.empty(4, np.int64)
    names = np.empty((64, 2), np.int64)  # distinct channel tokens (start, end)
    n_names = 0
    status = OK  # FALLBACK: a line only python-can's reader handles (the arrays are then unused)
    n = 0
    i = 0
    while i < b.size:
        j = i
        while j < b.size and b[j] != 10:
            j += 1
        nt = _tokens(b, i, j, starts, ends)
        i = j + 1
        if nt == 0:
            continue
        if nt == 4:
            if ends[3] - starts[3] != 1 or not (b[starts[3]] | 32) in (114, 116):
                status = FALLBACK
                break
        elif nt != 3:
            status = FALLBACK
            break
        s, e = starts[0], ends[0]
        if e - s < 3 or b[s] != 40 or b[e - 1] != 41:
            status = FALLBACK
            break
        ok, stamp = _float(b, s + 1, e - 1, pow10)
        if not ok:
            status = FALLBACK
            break
        # channel token, interned
        cs, ce = starts[1], ends[1]
        code = -1
        for q in range(n_names):
            a0, a1 = names[q, 0], names[q, 1]
            if a1 - a0 == ce - cs:
                same = True
                for r in range(ce - cs):
                    if b[a0 + r] != b[cs + r]:
                        same = False
                        break
                if same:
                    code = q
                    break
        if code < 0:
            if n_names == names.shape[0]:
                status = FALLBACK
                break
            names[n_names, 0] = cs
            names[n_names, 1] = ce
            code = n_names
            n_names += 1
        fs, fe = starts[2], ends[2]
        h = fs
        while h < fe and b[h] != 35:
            h += 1
        if h >= fe:
            status = FALLBACK
            break
        cid = _hex(b, fs, h)
        if cid < 0 or ((cid & 0x20000000) != 0 and (cid & 0x80) != 0):
            status = FALLBACK
            break
        d0 = h + 1
        is_fd = False
        if d0 < fe and b[d0] == 35:
            if d0 + 1 >= fe or _hexval(b[d0 + 1]) < 0 or b[d0 + 1] > 57:
                status = FALLBACK
                break
            is_fd = True
            d0 += 2
        o = off[n]
        if d0 < fe and (b[d0] | 32) == 114:  # remote
            status = FALLBACK
            break
        nbytes = fe - d0
        if nbytes % 2 != 0 or nbytes > 128:
            status = FALLBACK
            break
        for q in range(nbytes // 2):
            v = _hex(b, d0 + 2 * q, d0 + 2 * q + 2)
            if v < 0:
                status = FALLBACK
                break
            pay[o + q] = v
        if status != OK:
            break
        t[n] = stamp
        ch[n] = code
        aid[n] = cid & 0x1FFFFFFF
        ext[n] = h - fs > 3
        fd[n] = is_fd
        rtr[n] = False
        err[n] = False
        dlc[n] = nbytes // 2
        off[n + 1] = o + nbytes // 2
        n += 1
    return status, n, t, ch, aid, ext, fd, rtr, err, dlc, pay, off, names, n_names


def _candump(raw: bytes, path: Path):
    b = np.frombuffer(raw, np.uint8)
    status, n, *rest = _parse_candump(b, _POW10)
    cols, names, n_names = rest[:-2], rest[-2], rest[-1]
    if status != OK:
        return None
    labels = []
    for s, e in names[:n_names]:
        tok = raw[s:e].decode("utf-8", "replace")
        labels.append(str(int(tok)) if tok.isdigit() else tok)
    return _finish(n, cols, cols[1][:n], tuple(labels))


# suffix (without .gz) -> parser of the file's bytes; None from a parser means "use python-can"
FAST_READERS = {".blf": _blf, ".asc": _asc, ".log": _candump}


def read_fast(path: Path, suffix: str) -> RawFrames | None:
    """Frames through a compiled parser, or ``None`` when this file needs python-can's reader."""
    base = suffix.removesuffix(".gz")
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
