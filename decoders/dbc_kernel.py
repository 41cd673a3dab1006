"""The DBC decode as one compiled pass per message: cantools' database model (bit position, byte
order, length, sign, IEEE float, scale/offset, multiplexers, cascaded ones too) turned into a
``MessageLayout`` of arrays, and a numba kernel that reads every frame of that message straight
from a batch's payload bytes (``RawFrames.payload`` / ``offsets``: no per-message matrix is
gathered) and writes each physical value once, into the column block the decoded log keeps.

Why compiled rather than numpy expressions per signal: the numpy route makes a temporary per
byte and per signal, a gathered copy of every message's payload and another copy into the
growing columns — three passes over memory for one value; here it is one, in parallel with the
parser (the kernel releases the GIL). cantools' own ``decode_message`` is the reference the
tests compare with, on the shared DBC corpora (tests/decoders/test_dbc_vectorised.py).
"""
from __future__ import annotations

from dataclasses import dataclass

import numba as nb
import numpy as np

from ..models.jit_cache import announce_compiling

announce_compiling()

UNSIGNED, SIGNED, FLOAT32, FLOAT64 = 0, 1, 2, 3


@dataclass(frozen=True, eq=False)
class MessageLayout:
    """One message's signals as arrays, in decode order (a multiplexer before what it selects)."""
    names: tuple[str, ...]
    first_bit: np.ndarray  # little endian: the LSB's bit; big endian: the MSB's linear position (0 = MSB of byte 0)
    length: np.ndarray
    little: np.ndarray  # bool
    kind: np.ndarray  # UNSIGNED, SIGNED, FLOAT32, FLOAT64
    scale: np.ndarray
    offset: np.ndarray
    need: np.ndarray  # bytes a frame must have to hold the signal
    parent: np.ndarray  # the multiplexer's index in this order, -1 for none
    mux_ids: np.ndarray  # uint64, the multiplexer values that select signal s: mux_ids[mux_from[s]:mux_from[s+1]]
    mux_from: np.ndarray
    out_row: np.ndarray  # row of the output block (1 + k; row 0 is t_s), -1: decoded only to select others

    def __post_init__(self):
        check_layout(self)  # a layout that exists is one the kernel can run (below)

    @property
    def out_names(self) -> list[str]:
        """The names of the signals written out, in the order of their output rows."""
        return [n for n, r in sorted(zip(self.names, self.out_row.tolist(), strict=True), key=lambda x: x[1]) if r >= 0]

    def arrays(self):
        """The layout's arrays in the order the compiled ``decode_rows`` takes them."""
        return (self.first_bit, self.length, self.little, self.kind, self.scale, self.offset, self.need,
                self.parent, self.mux_ids, self.mux_from, self.out_row)


def _msb(start: int) -> int:
    """cantools keeps the DBC start bit (the MSB) of a Motorola signal; its linear position."""
    return (start // 8) * 8 + (7 - start % 8)


class LayoutError(ValueError):
    """A layout, or the arrays given with it, that the compiled decode would read or write out of
    bounds with: refused before the loop (the kernel itself checks no index, for speed)."""


MAX_BITS = 64  # the kernel's raw word; a signal wider than that (or of no bits) is never decoded
MAX_FRAME_BYTES = 64  # CAN FD's largest frame
NEVER = np.iinfo(np.int64).max  # ``need`` of a signal the kernel cannot read: no frame is that long


def _decodable(s) -> bool:
    """What the kernel can read: 1..64 bits (an IEEE float: exactly 32 or 64) starting inside a
    CAN FD frame. Anything else stays NaN (as a frame too short for it), never read."""
    n, start = int(s.length), int(s.start)
    if not (1 <= n <= MAX_BITS and 0 <= start < 8 * MAX_FRAME_BYTES):
        return False
    return not s.is_float or n in (32, 64)


def _decode_order(message) -> list:
    """The signals with each multiplexer before the signals it selects (cascades followed); a
    name listed twice is taken once, its first definition (``can_signals._check_names`` warns)."""
    by_name: dict = {}
    for s in message.signals:
        by_name.setdefault(s.name, s)
    order: list = []
    seen: set[str] = set()

    def visit(s, depth=0):
        if s.name in seen or depth > len(by_name):
            return
        parent = s.multiplexer_signal if s.multiplexer_ids is not None else None
        if parent in by_name:
            visit(by_name[parent], depth + 1)
        seen.add(s.name)
        order.append(s)

    for s in by_name.values():
        visit(s)
    return order


def layout_of(message, keep: set[str] | None = None) -> MessageLayout:
    """The message's layout; ``keep``: the signals to output (None: all), the others decoded
    only where a kept one's multiplexer needs them."""
    order = _decode_order(message)
    index = {s.name: i for i, s in enumerate(order)}
    kept = list(dict.fromkeys(s.name for s in message.signals if keep is None or s.name in keep))
    out_row = np.array([1 + kept.index(s.name) if s.name in kept else -1 for s in order], np.int64)
    first, need, length, mux_ids, mux_from = [], [], [], [], [0]
    for s in order:
        little = s.byte_order == "little_endian"
        if _decodable(s):
            first.append(s.start if little else _msb(s.start))
            length.append(int(s.length))
            last = (s.start + s.length - 1) // 8 if little else (_msb(s.start) + s.length - 1) // 8
            need.append(last + 1)
        else:  # read from no frame: no frame has this many bytes
            first.append(0)
            length.append(1)
            need.append(NEVER)
        has_mux = s.multiplexer_ids is not None and s.multiplexer_signal in index
        mux_ids += [int(x) for x in (s.multiplexer_ids if has_mux else ())]
        mux_from.append(len(mux_ids))
    kind = [FLOAT64 if s.is_float and s.length == 64 else FLOAT32 if s.is_float else SIGNED if s.is_signed else UNSIGNED
            for s in order]
    parent = [index[s.multiplexer_signal] if s.multiplexer_ids is not None and s.multiplexer_signal in index else -1
              for s in order]
    return MessageLayout(
        tuple(s.name for s in order), np.array(first, np.int64), np.array(length, np.int64),
        np.array([s.byte_order == "little_endian" for s in order], np.bool_), np.array(kind, np.int64),
        np.array([float(s.scale) for s in order]), np.array([float(s.offset) for s in order]),
        np.array(need, np.int64), np.array(parent, np.int64), np.array(mux_ids, np.uint64),
        np.array(mux_from, np.int64), out_row)


def check_layout(layout: MessageLayout) -> None:
    """Every index the kernel takes from the layout inside its arrays: one length for every
    per-signal array, 1..64 bits, fields inside the bytes ``need`` says, parents decoded before
    the signals they select, mux ranges inside ``mux_ids``, output rows distinct."""
    n = layout.first_bit.size
    per_signal = (layout.length, layout.little, layout.kind, layout.scale, layout.offset, layout.need,
                  layout.parent, layout.out_row)
    if len(layout.names) != n or any(a.shape != (n,) for a in per_signal) or layout.mux_from.shape != (n + 1,):
        raise LayoutError("the layout's arrays differ in length")
    if len(set(layout.names)) != n:
        raise LayoutError("a signal is named twice in the layout")
    if n == 0:
        return
    if (layout.length < 1).any() or (layout.length > MAX_BITS).any() or (layout.first_bit < 0).any():
        raise LayoutError("a signal of no bits, of more than 64, or before the frame's first bit")
    readable = layout.need != NEVER
    last_byte = (layout.first_bit + layout.length - 1) // 8
    if (layout.need[readable] < last_byte[readable] + 1).any() or (layout.need < 1).any():
        raise LayoutError("a signal reads past the bytes the layout says it needs")
    if ((layout.kind < UNSIGNED) | (layout.kind > FLOAT64)).any():
        raise LayoutError("a signal of an unknown kind")
    if ((layout.parent >= np.arange(n)) | (layout.parent < -1)).any():
        raise LayoutError("a multiplexed signal before its multiplexer")
    if layout.mux_from[0] != 0 or (np.diff(layout.mux_from) < 0).any() or layout.mux_from[-1] != layout.mux_ids.size:
        raise LayoutError("the multiplexer values' ranges do not cover their array")
    rows = layout.out_row[layout.out_row >= 0]
    if (rows < 1).any() or np.unique(rows).size != rows.size:
        raise LayoutError("two signals write one output row")


@nb.njit(cache=True, nogil=True, inline="always")
def _field(payload, a, first, n, little):
    """The signal's raw bits (uint64) from the frame starting at ``payload[a]``: the bytes it spans
    as one word (every operand uint64: a signed operand would turn numba's arithmetic to float),
    and a ninth byte for a field of more than 57 bits that starts inside a byte."""
    j0 = first >> 3
    sh = first & 7
    acc = np.uint64(0)
    if sh + n <= 64:  # within 8 bytes
        if little:
            for j in range(j0, (first + n - 1) // 8 + 1):
                acc |= np.uint64(payload[a + j]) << np.uint64(8 * (j - j0))
            acc >>= np.uint64(sh)
        else:
            j1 = (first + n - 1) // 8
            for j in range(j0, j1 + 1):
                acc = (acc << np.uint64(8)) | np.uint64(payload[a + j])
            acc >>= np.uint64(8 * (j1 + 1) - (first + n))
    else:  # 9 bytes: the first 8 as a word, the ninth's bits beside them
        ninth = np.uint64(payload[a + j0 + 8])
        if little:
            for j in range(8):
                acc |= np.uint64(payload[a + j0 + j]) << np.uint64(8 * j)
            acc = (acc >> np.uint64(sh)) | (ninth << np.uint64(64 - sh))
        else:
            for j in range(8):
                acc = (acc << np.uint64(8)) | np.uint64(payload[a + j0 + j])
            e = 72 - sh - n  # the 72 bits' low bits below the field: 0..7
            acc = (acc << np.uint64(8 - e)) | (ninth >> np.uint64(e))
    if n < 64:
        acc &= (np.uint64(1) << np.uint64(n)) - np.uint64(1)
    return acc


@nb.njit(cache=True, nogil=True)
def decode_rows(payload, starts, ends, rows, t_all, first_bit, length, little, kind, scale, offset, need, parent,
                mux_ids, mux_from, out_row, out, valid, at):
    """Frames ``rows`` of a batch (frame r: ``payload[starts[r]:ends[r]]`` at ``t_all[r]``) decoded into columns
    ``at``.. of ``out`` (row 0: t_s; a signal's row: out_row), NaN where a frame is too short for a
    signal or its multiplexer selects another; ``valid`` (same shape, or empty) says which values
    are there. Returns the frames too short for some signal."""
    n_sig = first_bit.size
    raw = np.zeros(n_sig, np.uint64)
    ok = np.zeros(n_sig, np.bool_)
    u64 = np.zeros(1, np.uint64)
    f64 = u64.view(np.float64)
    u32 = np.zeros(1, np.uint32)
    f32 = u32.view(np.float32)
    with_valid = valid.shape[0] > 0
    short = 0
    for i in range(rows.size):
        r = rows[i]
        a = starts[r]
        size = ends[r] - a
        col = at + i
        out[0, col] = t_all[r]
        lost = False
        for s in range(n_sig):
            fits = size >= need[s]
            lost = lost or (not fits and need[s] != NEVER)  # (a field no frame can hold: not a short frame)
            v = _field(payload, a, first_bit[s], length[s], little[s]) if fits else np.uint64(0)
            raw[s] = v
            good = fits
            p = parent[s]
            if good and p >= 0:
                good = False
                if ok[p]:
                    for q in range(mux_from[s], mux_from[s + 1]):
                        if mux_ids[q] == raw[p]:
                            good = True
                            break
            ok[s] = good
            o = out_row[s]
            if o < 0:
                continue
            if with_valid:
                valid[o, col] = good
            if not good:
                out[o, col] = np.nan
                continue
            k, n = kind[s], length[s]
            if k == UNSIGNED:
                x = float(v)
            elif k == SIGNED:
                if (v >> np.uint64(n - 1)) & np.uint64(1):  # negative: -(2**n - v), formed exactly in uint64
                    mask = np.uint64(0xFFFFFFFFFFFFFFFF) >> np.uint64(64 - n)
                    x = -float(((~v) & mask) + np.uint64(1))
                else:
                    x = float(v)
            elif k == FLOAT64:
                u64[0] = v
                x = f64[0]
            else:
                u32[0] = np.uint32(v & np.uint64(0xFFFFFFFF))
                x = float(f32[0])
            out[o, col] = x * scale[s] + offset[s]
        if lost:
            short += 1
    return short


NO_VALID = np.zeros((0, 0), np.bool_)


def decode_into(layout: MessageLayout, payload: np.ndarray, starts: np.ndarray, ends: np.ndarray, rows: np.ndarray,
                t_s: np.ndarray, out: np.ndarray, at: int, valid: np.ndarray = NO_VALID) -> int:
    """``decode_rows`` with the layout's arrays; returns the frames too short for some signal.
    For a batch's ``RawFrames``: ``starts, ends = offsets[:-1], offsets[1:]`` (views, no copy).

    Every index the loop will take is checked first (``check_layout`` once per layout; here the
    frames' rows and byte ranges, the output block's shape): a ``LayoutError``, never a write
    past an array."""
    _check_call(layout, payload, starts, ends, rows, t_s, out, valid, at)
    return int(decode_rows(payload, starts, ends, rows, t_s, *layout.arrays(), out, valid, at))


def _check_call(layout, payload, starts, ends, rows, t_s, out, valid, at) -> None:
    if payload.ndim != 1 or starts.ndim != 1 or ends.shape != starts.shape or t_s.shape != starts.shape:
        raise LayoutError("the frames' arrays differ in length")
    rows_out = layout.out_row.max(initial=0)
    if out.ndim != 2 or out.shape[0] <= rows_out or at < 0 or at + rows.size > out.shape[1]:
        raise LayoutError(f"an output block of {out.shape} for {rows_out + 1} rows of {rows.size} frames at {at}")
    if valid.size and valid.shape != out.shape:
        raise LayoutError("the validity block is not the output block's shape")
    if rows.size == 0:
        return
    if rows.min() < 0 or rows.max() >= starts.size:
        raise LayoutError("a frame row outside the batch")
    a, b = starts[rows], ends[rows]
    if a.min() < 0 or (b < a).any() or b.max() > payload.size:
        raise LayoutError("a frame's bytes outside the batch's payload")


@nb.njit(cache=True, nogil=True)
def group_by_message(arbitration_id, is_extended, is_error, is_remote, keys, key_message, n_messages):
    """A batch's data frames grouped by the DBC message they are, in one pass and without the GIL
    (a prefetching thread runs it): each frame's key ``id | extended << 32`` looked up in the
    sorted ``keys`` (message ``key_message[j]``), then a stable counting sort. Returns (rows,
    bounds): ``rows[bounds[k + 1]:bounds[k + 2]]`` are the frames of message k in log order,
    ``rows[bounds[0]:bounds[1]]`` those of ids not in the DBC; error and remote frames are in none."""
    n = arbitration_id.size
    nk = keys.size
    which = np.empty(n, np.int64)
    counts = np.zeros(n_messages + 1, np.int64)
    for i in range(n):
        if is_error[i] or is_remote[i]:
            which[i] = -2
            continue
        key = np.int64(arbitration_id[i]) | (np.int64(is_extended[i]) << 32)
        lo, hi = 0, nk
        while lo < hi:
            mid = (lo + hi) >> 1
            if keys[mid] < key:
                lo = mid + 1
            else:
                hi = mid
        m = key_message[lo] if lo < nk and keys[lo] == key else -1
        which[i] = m
        counts[m + 1] += 1
    bounds = np.zeros(n_messages + 2, np.int64)
    for k in range(n_messages + 1):
        bounds[k + 1] = bounds[k] + counts[k]
    at = bounds[:-1].copy()
    rows = np.empty(bounds[-1], np.int64)
    for i in range(n):
        w = which[i]
        if w >= -1:
            rows[at[w + 1]] = i
            at[w + 1] += 1
    return rows, bounds
