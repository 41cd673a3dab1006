"""DBC signal decoding, vectorised: cantools' database model (messages, signals, byte order,
sign, scale/offset, multiplexing), but the bits of every frame of one message extracted in
one numpy expression per signal instead of one ``decode_message`` call per frame.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def _field_le(payload: np.ndarray, start: int, n: int) -> np.ndarray:
    """Little-endian (Intel) field of n <= 57 bits starting at LSB bit ``start``."""
    b0, b1 = start // 8, (start + n - 1) // 8
    acc = np.zeros(payload.shape[0], np.uint64)
    for j in range(b0, b1 + 1):
        acc |= payload[:, j].astype(np.uint64) << np.uint64(8 * (j - b0))
    return (acc >> np.uint64(start - 8 * b0)) & np.uint64((1 << n) - 1)


def _field_be(payload: np.ndarray, msb: int, n: int) -> np.ndarray:
    """Big-endian (Motorola) field of n <= 57 bits whose MSB is at linear position ``msb``
    (0 = the MSB of byte 0, counting towards the LSB of the last byte)."""
    b0, b1 = msb // 8, (msb + n - 1) // 8
    acc = np.zeros(payload.shape[0], np.uint64)
    for j in range(b0, b1 + 1):
        acc |= payload[:, j].astype(np.uint64) << np.uint64(8 * (b1 - j))
    return (acc >> np.uint64(8 * (b1 + 1) - (msb + n))) & np.uint64((1 << n) - 1)


def raw_bits(payload: np.ndarray, *, start: int, length: int, byte_order: str) -> np.ndarray:
    """Unsigned raw value (uint64) of a signal, for every row of a uint8 payload matrix."""
    if byte_order == "little_endian":
        if length <= 57:
            return _field_le(payload, start, length)
        low = _field_le(payload, start, 32)
        high = _field_le(payload, start + 32, length - 32)
        return (high << np.uint64(32)) | low
    msb = (start // 8) * 8 + (7 - start % 8)  # cantools keeps the DBC start bit (the MSB) for Motorola
    if length <= 57:
        return _field_be(payload, msb, length)
    high = _field_be(payload, msb, length - 32)
    low = _field_be(payload, msb + length - 32, 32)
    return (high << np.uint64(32)) | low


def last_byte(*, start: int, length: int, byte_order: str) -> int:
    """Index of the highest payload byte a signal touches (frames shorter than this cannot hold it)."""
    if byte_order == "little_endian":
        return (start + length - 1) // 8
    msb = (start // 8) * 8 + (7 - start % 8)
    return (msb + length - 1) // 8


def physical(raw: np.ndarray, signal) -> np.ndarray:
    """Raw bits -> physical value: IEEE float, or two's complement when signed, then scale/offset."""
    n = signal.length
    if signal.is_float:
        with np.errstate(invalid="ignore"):  # NaN/inf bit patterns are values too (cantools gives them)
            value = raw.astype(np.uint32).view(np.float32).astype(np.float64) if n == 32 else raw.view(np.float64)
    elif signal.is_signed:
        if n < 64:  # sign-extend inside uint64, then read as int64
            high = np.uint64(((1 << 64) - 1) ^ ((1 << n) - 1))
            negative = (raw >> np.uint64(n - 1)) & np.uint64(1)
            raw = np.where(negative == 1, raw | high, raw)
        value = raw.view(np.int64).astype(np.float64)
    else:
        value = raw.astype(np.float64)
    return value * float(signal.scale) + float(signal.offset)


@dataclass(frozen=True)
class DecodedMessage:
    """Columns of one message over all its frames; NaN where a signal is absent (``valid``
    tells absent from an IEEE-float signal that really holds NaN)."""

    signals: dict[str, np.ndarray]
    valid: dict[str, np.ndarray]
    short_frames: int  # frames shorter than the DBC's length that lost a signal


def range_given(signal) -> bool:
    """Whether the DBC gives the signal a range ([0|0] is what DBC editors write for none)."""
    return signal.minimum is not None and signal.maximum is not None and not (signal.minimum == signal.maximum == 0)


def signal_range(signal) -> tuple[float, float, float]:
    """(lowest, highest, step) a DBC signal can say, in its unit: the DBC's minimum / maximum when
    it gives them (``range_given``), else what its bits, sign, scale and offset allow; step =
    |scale|. A sensor beyond that range reads the limit (saturation)."""
    scale, offset = float(signal.scale or 1.0), float(signal.offset or 0.0)
    if signal.is_float:
        bits_lo, bits_hi = -np.inf, np.inf
    elif signal.is_signed:
        bits_lo, bits_hi = -(2.0 ** (signal.length - 1)), 2.0 ** (signal.length - 1) - 1
    else:
        bits_lo, bits_hi = 0.0, 2.0 ** signal.length - 1
    lo, hi = sorted((bits_lo * scale + offset, bits_hi * scale + offset))
    if range_given(signal):
        lo, hi = float(signal.minimum), float(signal.maximum)
    return lo, hi, abs(scale)


def decode_frames(message, payload: np.ndarray, length: np.ndarray | None = None) -> DecodedMessage:
    """Decode every frame of one cantools ``Message`` at once.

    ``payload`` is (frames, bytes) uint8, zero-padded; ``length`` the bytes each frame
    really had (default: all). A signal is NaN in frames too short to hold it (counted in
    ``short_frames``) and in frames whose multiplexer selects another signal (cascaded
    multiplexers are followed to the top).
    """
    payload = np.ascontiguousarray(payload, np.uint8)
    n = payload.shape[0]
    need = max((last_byte(start=s.start, length=s.length, byte_order=s.byte_order) for s in message.signals), default=-1)
    if payload.shape[1] <= need:
        payload = np.pad(payload, ((0, 0), (0, need + 1 - payload.shape[1])))
    length = np.full(n, payload.shape[1]) if length is None else np.asarray(length)
    raws, fits = {}, {}
    for s in message.signals:
        raws[s.name] = raw_bits(payload, start=s.start, length=s.length, byte_order=s.byte_order)
        fits[s.name] = length > last_byte(start=s.start, length=s.length, byte_order=s.byte_order)
    by_name = {s.name: s for s in message.signals}
    valid: dict[str, np.ndarray] = {}

    def is_valid(s) -> np.ndarray:
        if s.name in valid:
            return valid[s.name]
        ok = fits[s.name].copy()
        if s.multiplexer_ids is not None and s.multiplexer_signal is not None:
            mux = by_name[s.multiplexer_signal]
            ok &= is_valid(mux) & np.isin(raws[mux.name], np.asarray(s.multiplexer_ids, np.uint64))
        valid[s.name] = ok
        return ok

    out = {}
    lost = np.zeros(n, bool)
    for s in message.signals:
        ok = is_valid(s)
        lost |= ~fits[s.name]
        out[s.name] = np.where(ok, physical(raws[s.name], s), np.nan)
    return DecodedMessage(out, {s.name: valid[s.name] for s in message.signals}, int(lost.sum()))
