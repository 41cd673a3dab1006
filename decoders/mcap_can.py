"""ROS 2 ``can_msgs/msg/Frame`` messages of an MCAP channel parsed as arrays by a compiled kernel
(the CDR layout of that one message type), instead of one mcap-ros2 deserialisation per message.

Layout (little-endian CDR, offsets after the 4-byte encapsulation header, each field aligned to
its size): header.stamp (int32 sec, uint32 nanosec), header.frame_id (uint32 length with the NUL,
bytes), uint32 id, bool is_rtr, bool is_extended, bool is_error, uint8 dlc, uint8[8] data.
A message that does not fit it (another encapsulation, a short buffer) makes the kernel decline
the batch; the caller then decodes it with mcap's decoder, message by message."""
from __future__ import annotations

import numba as nb
import numpy as np

from ..models.jit_cache import announce_compiling
from .fast_can.blf_objects import _u32  # a little-endian uint32 at a byte offset
from .fast_can.common import RawFrames, intern

announce_compiling()


@nb.njit(cache=True)
def _parse_frames(b, start, end):
    """(ok, id, rtr, ext, err, dlc, payload (n, 8), payload lengths, channel code, names (start, end))."""
    n = start.size
    aid = np.empty(n, np.uint32)
    rtr = np.empty(n, np.bool_)
    ext = np.empty(n, np.bool_)
    err = np.empty(n, np.bool_)
    dlc = np.empty(n, np.uint8)
    pay = np.zeros((n, 8), np.uint8)
    length = np.empty(n, np.int64)
    code = np.empty(n, np.int64)
    names = np.empty((64, 2), np.int64)
    n_names = 0
    for i in range(n):
        s, e = start[i], end[i]
        if e - s < 4 + 12 or b[s] != 0 or b[s + 1] != 1:  # CDR little-endian only
            return False, aid, rtr, ext, err, dlc, pay, length, code, names[:0]
        base = s + 4
        k = _u32(b, base + 8)  # frame_id's length, its NUL included
        if k < 1 or base + 12 + k > e:
            return False, aid, rtr, ext, err, dlc, pay, length, code, names[:0]
        ns, ne = base + 12, base + 12 + k - 1  # the name without its NUL
        q = (12 + k + 3) // 4 * 4  # the id, aligned to 4 from the CDR origin
        if base + q + 16 > e:
            return False, aid, rtr, ext, err, dlc, pay, length, code, names[:0]
        c, n_names = intern(b, ns, ne, names, n_names)
        if c < 0:
            return False, aid, rtr, ext, err, dlc, pay, length, code, names[:0]
        code[i] = c
        p = base + q
        aid[i] = np.uint32(_u32(b, p))
        rtr[i] = b[p + 4] != 0
        ext[i] = b[p + 5] != 0
        err[i] = b[p + 6] != 0
        dlc[i] = b[p + 7]
        m = 0 if rtr[i] else min(np.int64(b[p + 7]), 8)  # a remote frame carries no data
        for j in range(m):
            pay[i, j] = b[p + 8 + j]
        length[i] = m
    return True, aid, rtr, ext, err, dlc, pay, length, code, names[:n_names]


def can_frame_table(raw: bytes, start: np.ndarray, end: np.ndarray, log_time_ns: np.ndarray):
    """The frames of one channel's ``can_msgs/msg/Frame`` messages (payloads ``raw[start:end]``)
    as a ``RawFrames``, t_s from the log times; None when a message does not fit the layout."""
    b = np.frombuffer(raw, np.uint8)
    ok, aid, rtr, ext, err, dlc, pay, length, code, names = _parse_frames(b, start.astype(np.int64),
                                                                           end.astype(np.int64))
    if not ok:
        return None
    labels = tuple(bytes(raw[s:e]).decode("utf-8", "replace") or None for s, e in names.tolist())
    offsets = np.concatenate([[0], np.cumsum(length)]).astype(np.int64)
    flat = pay[np.arange(8)[None, :] < length[:, None]]  # row by row, each frame's real bytes
    n = aid.size
    return RawFrames(log_time_ns.astype(np.float64) / 1e9, code, labels, aid, ext, np.zeros(n, bool), rtr, err, dlc,
                     flat, offsets)

