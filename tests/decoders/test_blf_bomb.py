"""A BLF container that inflates far beyond what its header declares (a compression bomb, 2400:1)
is inflated to its declared size (and a margin) only and counted damaged: never allocated whole (the sizes here
are zlib's own output, not the reader's)."""
from __future__ import annotations

import zlib

import pytest

from rigreplay.decoders.fast_can.blf_containers import INFLATE_MARGIN, MAX_INFLATED, _inflate_one, _salvage


@pytest.mark.slow
def test_a_bomb_container_stops_at_its_declared_size():
    bomb = zlib.compress(b"\0" * (300 << 20), 9)  # 300 MiB of zeros in about 300 KB
    assert len(bomb) < 1 << 20
    out, damaged = _inflate_one((2, bomb, 0, 128 << 10))
    assert damaged and len(out) == (128 << 10) + INFLATE_MARGIN  # its declared size and the margin, no more
    out, damaged = _inflate_one((2, bomb, 0, 1 << 40))  # a declared size beyond any container's
    assert damaged and len(out) == MAX_INFLATED
    assert len(_salvage(bomb[: len(bomb) // 2] + b"garbage")) <= MAX_INFLATED


def test_an_honest_container_inflates_whole_and_intact():
    data = bytes(range(256)) * 512
    out, damaged = _inflate_one((2, zlib.compress(data), 0, len(data)))
    assert out == data and not damaged
