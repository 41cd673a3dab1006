"""What the three compiled readers share: statuses, the column arrays a parser fills
(``Columns``, allocated by ``_alloc`` in this order), the frames they make (``RawFrames``), and
the byte-level helpers of the two text formats."""
from __future__ import annotations

from collections import namedtuple
from dataclasses import dataclass

import numba as nb
import numpy as np

from ...models.jit_cache import announce_compiling

announce_compiling()  # one line on stderr when kernels start compiling (a cold cache)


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
    expected_frames: int | None = None  # frames the whole log holds about (a batch's hint: its file header)


@nb.njit(cache=True)
def _alloc(n_frames, n_bytes):
    return (np.empty(n_frames, np.float64), np.empty(n_frames, np.int64), np.empty(n_frames, np.uint32),
            np.empty(n_frames, np.bool_), np.empty(n_frames, np.bool_), np.empty(n_frames, np.bool_),
            np.empty(n_frames, np.bool_), np.empty(n_frames, np.uint8), np.empty(n_bytes, np.uint8),
            np.zeros(n_frames + 1, np.int64))


def no_columns():
    """``_alloc(0, 0)`` made by numpy. Called from Python, a cached kernel that other loaded kernels
    call inside them fails numba's boxing of its result ("'descr' is NULL": the kernel's
    environment is the one of the first library that linked it), so Python never calls ``_alloc``."""
    b = np.empty(0, np.bool_)
    return (np.empty(0, np.float64), np.empty(0, np.int64), np.empty(0, np.uint32), b, b.copy(), b.copy(), b.copy(),
            np.empty(0, np.uint8), np.empty(0, np.uint8), np.zeros(1, np.int64))


# The column arrays every parser fills, in the order ``_alloc`` returns them (the compiled
# parsers pass them as a plain tuple; Python names them here).
Columns = namedtuple("Columns", "t_s channel arbitration_id is_extended_id is_fd is_remote_frame is_error_frame "
                                "dlc payload offsets")


def _int_channels(ch: np.ndarray):
    """(code per frame, channel names): the distinct channel numbers, sorted. Channel numbers span
    a small range: a table lookup (linear, no sort and its temporaries of 10 M-frame logs), or
    none when the numbers are 0, 1, ... themselves (one channel: the common log)."""
    lo, hi = (int(ch.min()), int(ch.max())) if ch.size else (-1, -1)
    same = ch.dtype == np.int64  # the codes' type: the numbers themselves can be the codes

    def own():  # a copy where ``ch`` is a short view of a parser's upper-bound array (as ``_finish`` cuts)
        return ch.copy() if ch.base is not None and ch.base.size > 1.25 * ch.size + 64 else ch

    if lo == hi == 0 and same:  # one channel, numbered 0 (a BLF's channel 1)
        return own(), ("0",)
    if lo >= 0 and hi < 1 << 16:
        present = np.flatnonzero(np.bincount(ch))
        if present.size == hi + 1 and same:  # every number from 0 up is there
            return own(), tuple(str(v) for v in range(hi + 1))
        lookup = np.zeros(int(present[-1]) + 1, np.int64)
        lookup[present] = np.arange(present.size)
        return lookup[ch], tuple(str(int(v)) for v in present)
    values, codes = np.unique(ch, return_inverse=True)
    return codes, tuple(str(int(v)) for v in values)


def _finish(n, cols, codes, names, *, incomplete=None) -> RawFrames:
    """The parsers' columns cut to the ``n`` frames read, as copies: a view would keep the whole
    upper-bound allocation alive (for BLF the payload buffer is as large as the decompressed stream,
    ~6x the payload bytes)."""
    c = Columns._make(cols)

    def cut(x, m):  # copy only what is well over size (a near-fit view wastes little and copies nothing)
        return x[:m].copy() if x.size > 1.25 * m + 64 else x[:m]

    return RawFrames(cut(c.t_s, n), codes, names, cut(c.arbitration_id, n), cut(c.is_extended_id, n),
                     cut(c.is_fd, n), cut(c.is_remote_frame, n), cut(c.is_error_frame, n), cut(c.dlc, n),
                     cut(c.payload, int(c.offsets[n])), cut(c.offsets, n + 1), incomplete)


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


@nb.njit(cache=True)
def intern(b, s, e, names, n_names):
    """(code, n_names) of the token b[s:e] in the table ``names`` of (start, end) rows holding
    ``n_names`` distinct tokens, added when new; code -1 when the table is full."""
    for q in range(n_names):
        a0, a1 = names[q, 0], names[q, 1]
        if a1 - a0 == e - s:
            same = True
            for r in range(e - s):
                if b[a0 + r] != b[s + r]:
                    same = False
                    break
            if same:
                return q, n_names
    if n_names == names.shape[0]:
        return -1, n_names
    names[n_names, 0], names[n_names, 1] = s, e
    return n_names, n_names + 1


@nb.njit(cache=True)
def fill_payload_matrix(payload, starts, lengths, out):
    """out[i, :lengths[i]] = payload[starts[i]:starts[i] + lengths[i]], in one pass (numpy's fancy
    indexing needs two index arrays as long as all the payload bytes)."""
    for i in range(out.shape[0]):
        a = starts[i]
        for j in range(lengths[i]):
            out[i, j] = payload[a + j]


def concat_frames(batches: list[RawFrames]) -> RawFrames:
    """Batches of one log as one ``RawFrames`` (channel codes mapped onto the union of the names;
    payload offsets shifted); ``incomplete`` is the last batch's."""
    if len(batches) == 1:
        return batches[0]
    names = tuple(dict.fromkeys(n for b in batches for n in b.channel_names))
    where = {n: i for i, n in enumerate(names)}
    codes = [np.array([where[n] for n in b.channel_names], np.int64)[b.channel_code] if b.t_s.size
             else np.zeros(0, np.int64) for b in batches]
    base = np.cumsum([0] + [int(b.offsets[-1] - b.offsets[0]) for b in batches[:-1]])
    offsets = np.concatenate([np.zeros(1, np.int64)] + [b.offsets[1:] - b.offsets[0] + s
                                                        for b, s in zip(batches, base, strict=True)])
    pay = np.concatenate([b.payload[b.offsets[0]:b.offsets[-1]] for b in batches])

    def cat(name):
        return np.concatenate([getattr(b, name) for b in batches])

    return RawFrames(cat("t_s"), np.concatenate(codes), names, cat("arbitration_id"), cat("is_extended_id"),
                     cat("is_fd"), cat("is_remote_frame"), cat("is_error_frame"), cat("dlc"), pay, offsets,
                     batches[-1].incomplete)


def select_frames(frames: RawFrames, keep: np.ndarray) -> RawFrames:
    """The frames where ``keep`` (bool, one per frame) is True, payloads packed anew."""
    idx = np.flatnonzero(keep)
    lo, hi = frames.offsets[idx], frames.offsets[idx + 1]
    length = hi - lo
    off = np.concatenate([[0], np.cumsum(length)]).astype(np.int64)
    pay = frames.payload[np.repeat(lo - off[:-1], length) + np.arange(off[-1])]  # each kept frame's bytes, packed
    return RawFrames(frames.t_s[idx], frames.channel_code[idx], frames.channel_names, frames.arbitration_id[idx],
                     frames.is_extended_id[idx], frames.is_fd[idx], frames.is_remote_frame[idx],
                     frames.is_error_frame[idx], frames.dlc[idx], pay, off, frames.incomplete, frames.expected_frames)


def plausible_frames(frames: RawFrames, start_s: float, stop_s: float) -> tuple[RawFrames, int]:
    """After damage, frames whose timestamp lies outside the file's own start..stop (from its
    header, 1 s margin) are garbage inflated from a corrupt (BLF) container: dropped (and counted)."""
    if not stop_s > start_s:
        return frames, 0
    keep = (frames.t_s >= start_s - 1.0) & (frames.t_s <= stop_s + 1.0)
    if keep.all():
        return frames, 0
    return select_frames(frames, keep), int((~keep).sum())


def _join(parts):
    """One set of columns (``_alloc``'s) from several runs of the BLF parser (payload offsets and
    big-tick rows shifted)."""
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


def _no_big_ticks():
    """The parser's big-tick arrays (ticks, rows, 10 µs flags) of a run with no frames."""
    return np.zeros(0, np.uint64), np.zeros(0, np.int64), np.zeros(0, np.bool_)
