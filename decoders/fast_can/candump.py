"""candump .log lines (``(t) channel id#data``) by a compiled kernel."""
from __future__ import annotations

from pathlib import Path

import numba as nb
import numpy as np

from ...models.jit_cache import announce_compiling
from .common import _POW10, FALLBACK, OK, _alloc, _finish, _float, _hex, _hexval, _tokens, intern
from .text_stream import text_batches

announce_compiling()  # one line on stderr when kernels start compiling (a cold cache)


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
        code, n_names = intern(b, starts[1], ends[1], names, n_names)  # the channel token
        if code < 0:
            status = FALLBACK
            break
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


def _candump_lines(lines: bytes, path: Path, offset: int = 0):
    """Frames of candump lines, None when python-can must read them."""
    b = np.frombuffer(lines, np.uint8)
    status, n, *rest = _parse_candump(b, _POW10)
    cols, names, n_names = rest[:-2], rest[-2], rest[-1]
    if status != OK:
        return None
    labels = []
    for s, e in names[:n_names]:
        tok = lines[s:e].decode("utf-8", "replace")
        labels.append(str(int(tok)) if tok.isdigit() else tok)
    return _finish(n, cols, cols[1][:n], tuple(labels))


def candump_batches(raw, path: Path, *, chunk_bytes: int | None = None):
    """The frames of a candump log a stretch of lines at a time (``text_stream``), None when
    python-can must read it (its first stretch declined)."""
    return text_batches(raw, path, base=".log", start=0, header=b"", parse=_candump_lines,
                        incomplete=lambda r: None, chunk_bytes=chunk_bytes)


def _candump(raw: bytes, path: Path):
    """All frames of a candump log's bytes at once (None: python-can reads it)."""
    it = candump_batches(raw, path, chunk_bytes=max(len(raw), 1))
    return None if it is None else next(it)
