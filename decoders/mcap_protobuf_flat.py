"""Flat protobuf messages of an MCAP channel parsed as arrays by a compiled wire-format kernel,
instead of one ``FromString`` per message.

Only messages whose fields are all singular scalars of the types in ``SCALARS`` (no strings,
bytes, sub-messages, repeated fields or explicit defaults) are taken; anything else — or a
message whose wire types do not fit its descriptor — makes the caller decode the batch with
mcap's protobuf decoder, message by message. Values follow protobuf's rules: the last
occurrence of a field wins, an absent field reads as 0 (proto3's default), unknown fields are
skipped."""
from __future__ import annotations

import numba as nb
import numpy as np
import polars as pl

from ..models.jit_cache import announce_compiling

announce_compiling()

# FieldDescriptorProto type -> (wire type, bits -> values, polars dtype)
_MASK32 = np.uint64(0xFFFFFFFF)


def _i32(bits):
    return (bits & _MASK32).astype(np.uint32).view(np.int32).astype(np.int64)


def _zigzag(bits):
    return (bits >> np.uint64(1)).view(np.int64) ^ -(bits & np.uint64(1)).view(np.int64)


SCALARS = {
    1: (1, lambda b: b.view(np.float64), pl.Float64),  # double
    2: (5, lambda b: (b & _MASK32).astype(np.uint32).view(np.float32).astype(np.float64), pl.Float64),  # float
    3: (0, lambda b: b.view(np.int64), pl.Int64),  # int64
    5: (0, _i32, pl.Int64),  # int32
    8: (0, lambda b: b != 0, pl.Boolean),  # bool
    13: (0, lambda b: (b & _MASK32).astype(np.int64), pl.Int64),  # uint32
    14: (0, _i32, pl.Int64),  # enum
    15: (5, _i32, pl.Int64),  # sfixed32
    16: (1, lambda b: b.view(np.int64), pl.Int64),  # sfixed64
    17: (0, lambda b: _i32(_zigzag(b & _MASK32).view(np.uint64)), pl.Int64),  # sint32
    18: (0, _zigzag, pl.Int64),  # sint64
    7: (5, lambda b: (b & _MASK32).astype(np.int64), pl.Int64),  # fixed32
}


@nb.njit(cache=True)
def _varint(b, i, end):
    v = np.uint64(0)
    shift = np.uint64(0)
    while i < end and shift < 70:
        c = b[i]
        i += 1
        v |= np.uint64(c & 0x7F) << shift
        if c < 0x80:
            return True, v, i
        shift += np.uint64(7)
    return False, v, i


@nb.njit(cache=True)
def _fixed(b, i, size):
    v = np.uint64(0)
    for k in range(size):
        v |= np.uint64(b[i + k]) << np.uint64(8 * k)
    return v


@nb.njit(cache=True)
def _parse(b, start, end, slot, wire):
    """(ok, bits (messages, columns)): column slot[field number]'s last value per message."""
    n = start.size
    out = np.zeros((n, wire.size), np.uint64)
    for m in range(n):
        i, e = start[m], end[m]
        while i < e:
            ok, key, i = _varint(b, i, e)
            if not ok:
                return False, out
            field = np.int64(key >> np.uint64(3))
            wt = np.int64(key & np.uint64(7))
            col = slot[field] if 0 <= field < slot.size else -1
            if col >= 0 and wt != wire[col]:
                return False, out  # packed, or another type than the descriptor's
            if wt == 0:
                ok, v, i = _varint(b, i, e)
                if not ok:
                    return False, out
            elif wt == 1 or wt == 5:
                size = 8 if wt == 1 else 4
                if i + size > e:
                    return False, out
                v = _fixed(b, i, size)
                i += size
            elif wt == 2:
                ok, ln, i = _varint(b, i, e)
                if not ok or i + np.int64(ln) > e:
                    return False, out
                i += np.int64(ln)
                continue
            else:
                return False, out  # groups
            if col >= 0:
                out[m, col] = v
    return True, out


def flat_layout(schema):
    """(names, field numbers, FieldDescriptorProto types) of a flat scalar protobuf message, or None."""
    from google.protobuf.descriptor_pb2 import FieldDescriptorProto, FileDescriptorSet

    if schema is None or schema.encoding != "protobuf":
        return None
    try:
        fds = FileDescriptorSet.FromString(schema.data)
    except Exception:  # a malformed schema: mcap's decoder reports it
        return None
    for fd in fds.file:
        for msg in fd.message_type:
            if (f"{fd.package}.{msg.name}" if fd.package else msg.name) != schema.name:
                continue
            fields = list(msg.field)
            if any(f.label == FieldDescriptorProto.LABEL_REPEATED or f.type not in SCALARS or f.HasField("default_value")
                   or f.number >= 1 << 16 for f in fields):
                return None
            return [f.name for f in fields], [f.number for f in fields], [f.type for f in fields]
    return None


def flat_table(layout, raw: bytes, start: np.ndarray, end: np.ndarray, log_time_ns: np.ndarray):
    """The messages ``raw[start:end]`` of a ``flat_layout`` as a polars frame (t_s, fields in
    descriptor order, as mcap's decoder would give them), None when one does not fit."""
    names, numbers, types = layout
    slot = np.full(max(numbers, default=0) + 1, -1, np.int64)
    slot[np.array(numbers, np.int64)] = np.arange(len(numbers))
    wire = np.array([SCALARS[t][0] for t in types], np.int64)
    ok, bits = _parse(np.frombuffer(raw, np.uint8), start.astype(np.int64), end.astype(np.int64), slot, wire)
    if not ok:
        return None
    cols = {"t_s": log_time_ns.astype(np.float64) / 1e9}
    for k, (name, t) in enumerate(zip(names, types, strict=True)):
        cols[name] = pl.Series(name, SCALARS[t][1](np.ascontiguousarray(bits[:, k])), dtype=SCALARS[t][2])
    return pl.DataFrame(cols)
