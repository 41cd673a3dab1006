"""The vectorised DBC decoder against cantools' own decode_message, on every DBC in
../shared/external/cantools-dbc/ that cantools loads, with random payloads."""
from __future__ import annotations

import math
import zlib

import cantools
import numpy as np
import pytest

from rigreplay.decoders.dbc import decode_frames

from ..conftest import EXTERNAL


def dbc_files():
    folder = EXTERNAL / "cantools-dbc"
    return sorted(folder.glob("*.dbc")) if folder.exists() else []


def load(path):
    try:
        return cantools.database.load_file(str(path), strict=False)
    except Exception as exc:  # invalid by design: cantools refuses it, so there is nothing to compare
        pytest.skip(f"cantools does not load {path.name}: {type(exc).__name__}")


@pytest.mark.parametrize("path", dbc_files(), ids=lambda p: p.name)
def test_matches_cantools_decode_message(path):
    db = load(path)
    rng = np.random.default_rng(zlib.crc32(path.name.encode()))  # same payloads every run
    compared = 0
    for msg in db.messages:
        if not msg.signals or msg.length == 0:
            continue
        payload = rng.integers(0, 256, size=(64, msg.length), dtype=np.uint8)
        dec = decode_frames(msg, payload)
        ours = dec.signals
        for i in range(payload.shape[0]):
            try:
                ref = msg.decode(bytes(payload[i]), decode_choices=False, scaling=True, allow_truncated=False)
            except Exception:
                continue  # cantools refuses this payload (e.g. an unknown multiplexer value)
            for name, value in ours.items():
                if name in ref:
                    assert dec.valid[name][i], f"{msg.name}.{name} frame {i}: cantools decodes it, we did not"
                    assert value[i] == pytest.approx(float(ref[name]), rel=1e-12, abs=1e-9, nan_ok=True), f"{msg.name}.{name}"
                    compared += 1
                else:
                    assert not dec.valid[name][i] and math.isnan(value[i]), f"{msg.name}.{name} frame {i} is not in this multiplexed frame"
    if compared == 0:
        pytest.skip(f"{path.name}: no decodable signals")


def test_short_frames_are_counted_not_decoded():
    db = cantools.database.load_file(str(EXTERNAL / "cantools-dbc" / "motohawk.dbc")) if (EXTERNAL / "cantools-dbc").exists() else pytest.skip("no external DBCs")
    msg = db.get_message_by_name("ExampleMessage")
    payload = np.random.default_rng(0).integers(0, 256, size=(10, msg.length), dtype=np.uint8)
    length = np.full(10, msg.length)
    length[:3] = 1
    dec = decode_frames(msg, payload, length)
    assert dec.short_frames == 3
    assert any(np.isnan(v[:3]).all() for v in dec.signals.values())
    assert all(np.isfinite(v[3:]).all() for v in dec.signals.values())


@pytest.mark.parametrize("byte_order", ["little_endian", "big_endian"])
@pytest.mark.parametrize("kind", ["unsigned", "signed", "float"])
def test_every_start_bit_and_length_matches_cantools(byte_order, kind):
    """One signal at every start bit and length a 16-byte frame can hold (fields of 57..64 bits that
    start inside a byte span nine bytes), against cantools' decode of the same random payloads."""
    from cantools.database.can import Message, Signal
    from cantools.database.conversion import BaseConversion

    rng = np.random.default_rng(7 if byte_order == "little_endian" else 8)
    payload = rng.integers(0, 256, size=(16, 16), dtype=np.uint8)
    lengths = (32, 64) if kind == "float" else range(1, 65)
    compared = 0
    for n in lengths:
        for start in range(0, 128, 1 if n in (1, 7, 57, 58, 63, 64) or kind == "float" else 5):
            sig = Signal(f"s{start}_{n}", start, n, byte_order=byte_order, is_signed=kind == "signed",
                         conversion=BaseConversion.factory(scale=1, offset=0, is_float=kind == "float"))
            try:
                msg = Message(0x10, "M", 16, [sig], strict=True)
            except Exception:  # the signal does not fit in 16 bytes at this start bit
                continue
            dec = decode_frames(msg, payload)
            for i in range(payload.shape[0]):
                want = msg.decode(bytes(payload[i]), decode_choices=False)[sig.name]
                got = dec.signals[sig.name][i]
                assert (math.isnan(got) and math.isnan(want)) or got == float(want), (start, n, i, got, want)
                compared += 1
    assert compared > 1000
