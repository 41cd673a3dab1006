"""Vector ASC: classic data frames by a compiled kernel, every other line checked against python-can's pattern."""
from __future__ import annotations

import re
from pathlib import Path

import numba as nb
import numpy as np

from ...models.jit_cache import announce_compiling
from .common import (_DLC2LEN, _POW10, FALLBACK, OK, _alloc, _finish, _float, _hex, _hexval, _int_channels, _lower_eq,
                     _tokens, _ws)
from .text_stream import text_batches

announce_compiling()  # one line on stderr when kernels start compiling (a cold cache)


_RX = np.frombuffer(b"rx", np.uint8)
_TX = np.frombuffer(b"tx", np.uint8)


@nb.njit(cache=True)
def _all_hex(b, i, j):
    """b[i:j] is one or more hex digits."""
    if j <= i:
        return False
    for k in range(i, j):  # noqa: SIM110  (a loop: numba compiles it, not all() of a generator)
        if _hexval(b[k]) < 0:
            return False
    return True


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
    other = np.empty((n_lines, 3), np.int64)  # (start, end, frames before it) of each line not parsed here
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
            other[n_other, 2] = n
            n_other += 1
            continue
        s, e = starts[2], ends[2]
        extended = e - s > 1 and (b[e - 1] == 120 or b[e - 1] == 88)
        cid = _hex(b, s, e - 1 if extended else e)
        c5 = b[starts[4]]
        if c5 == 114 or c5 == 82:  # remote frames: python-can's reader
            status = FALLBACK
            break
        d = _hex(b, starts[5], ends[5])
        # an id or a length that is not hex at all is damage (Python says where); a hex one the
        # compiled parser does not take (a long id, a length over 15) is python-can's to read
        garbled = not _all_hex(b, s, e - 1 if extended else e) or not _all_hex(b, starts[5], ends[5])
        if not garbled and (cid < 0 or d < 0 or d > 15):
            status = FALLBACK
            break
        length = dlc2len[d] if 0 <= d <= 15 else 0
        want = min(length, 8)
        o = off[n]
        got = 0
        k = ends[5]
        while got < want and not garbled:
            while k < line_end and _ws(b[k]):
                k += 1
            if k >= line_end:
                break
            q = k
            while q < line_end and not _ws(b[q]):
                q += 1
            v = _hex(b, k, q)
            if not _all_hex(b, k, q):
                garbled = True
                break
            if v < 0 or v > 255:
                status = FALLBACK
                break
            pay[o + got] = v
            got += 1
            k = q
        if status != OK:
            break
        if garbled:
            other[n_other, 0] = line_start
            other[n_other, 1] = line_end
            other[n_other, 2] = n
            n_other += 1
            continue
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


def asc_cut(raw: bytes) -> str | None:
    """An ASC log ends with its 'End TriggerBlock' line; without it, the log was cut."""
    return None if b"end triggerblock" in raw[-256:].lower() else "no 'End TriggerBlock' line at its end (the log was cut)"


# a line that is damage, not one of the many kinds of ASC line python-can skips (comments,
# statistics, trigger blocks, events): bytes no text log has, or a frame line the parser refused
# (a timestamp, id, length or byte that is not a number)
_NOT_TEXT = re.compile(rb"[\x00-\x08\x0e-\x1f\x7f-\xff]")
_FRAME_LIKE = re.compile(rb"^\s*\S+\s+\d+\s+\S+\s+(rx|tx)(\s|$)", re.IGNORECASE)
# the lines python-can reads as frames: its can.io.asc.ASC_MESSAGE_REGEX, copied so that reading an
# ASC does not import python-can (and asammdf, pandas); tests/test_startup_imports.py keeps them equal
PYTHON_CAN_FRAME = re.compile(r"\d+\.\d+\s+(\d+\s+(\w+\s+(Tx|Rx)|ErrorFrame)|CANFD)", re.ASCII | re.IGNORECASE)


def _asc_lines(lines: bytes, path: Path, offset: int = 0):
    """Frames of ASC frame lines (after the header, base hex), None when python-can must read them;
    damaged lines are skipped and counted in a note that says where (``text_stream``)."""
    b = np.frombuffer(lines, np.uint8)
    status, n, *rest = _parse_asc(b, 0, _POW10, _DLC2LEN, _RX, _TX)
    cols, other, n_other = rest[:-2], rest[-2], rest[-1]
    if status != OK:
        return None
    damaged = []
    for s, e, before in other[:n_other].tolist():
        raw = lines[s:e]
        if _NOT_TEXT.search(raw) or _FRAME_LIKE.match(raw):
            damaged.append((s, e - s, before))
            continue
        line = raw.decode("utf-8", "replace").strip()
        if PYTHON_CAN_FRAME.match(line) and not re.match(r"^\d+\.\d+\s+Start of measurement", line):
            return None  # a frame kind parsed only by python-can (error, remote, CAN FD)
    codes, names = _int_channels(cols[1][:n])
    if damaged:
        from .text_stream import note_damaged_lines

        note_damaged_lines(path, ".asc", offset, damaged, cols[0][:n])
    return _finish(n, cols, codes, names)


def asc_batches(raw, path: Path, *, chunk_bytes: int | None = None):
    """The frames of an ASC log a stretch of lines at a time (``text_stream``), None when
    python-can must read it (a decimal base, or its first stretch declined)."""
    begin, hexbase = _asc_header_end(raw)
    if not hexbase:
        return None
    return text_batches(raw, path, base=".asc", start=begin, header=raw[:begin], parse=_asc_lines,
                        incomplete=lambda r: asc_cut(r[-256:]), chunk_bytes=chunk_bytes)


def _asc(raw: bytes, path: Path):
    """All frames of an ASC log's bytes at once (None: python-can reads it)."""
    it = asc_batches(raw, path, chunk_bytes=max(len(raw), 1))
    return None if it is None else next(it)
