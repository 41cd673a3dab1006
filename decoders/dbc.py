"""DBC signal decoding over all frames of a message at once: cantools' database model (messages,
signals, byte order, sign, scale/offset, multiplexing) read by the compiled pass of
``dbc_kernel`` instead of one ``decode_message`` call per frame; the signal ranges a DBC gives.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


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
    """Decode every frame of one cantools ``Message`` at once (the compiled pass of
    ``dbc_kernel``; ``SignalDecoder`` calls it on a batch's bytes directly).

    ``payload`` is (frames, bytes) uint8, zero-padded; ``length`` the bytes each frame
    really had (default: all). A signal is NaN in frames too short to hold it (counted in
    ``short_frames``) and in frames whose multiplexer selects another signal (cascaded
    multiplexers are followed to the top).
    """
    from .dbc_kernel import decode_into, layout_of

    payload = np.ascontiguousarray(payload, np.uint8)
    n, width = payload.shape
    length = np.full(n, width, np.int64) if length is None else np.asarray(length, np.int64)
    starts = np.arange(n, dtype=np.int64) * width
    layout = layout_of(message)
    names = layout.out_names
    out = np.empty((1 + len(names), n))
    valid = np.empty((1 + len(names), n), np.bool_)
    short = decode_into(layout, payload.reshape(-1), starts, starts + np.minimum(length, width), np.arange(n),
                        np.zeros(n), out, 0, valid)
    return DecodedMessage({k: out[1 + i] for i, k in enumerate(names)}, {k: valid[1 + i] for i, k in enumerate(names)},
                          short)
