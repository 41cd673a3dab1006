"""MCAP chunks that inflate far beyond what they declare (a compression bomb: zstd turns hundreds
of MB of zeros into kB) and records that declare more bytes than the file holds: read with the
memory the real data need, the readable messages kept, the damage said (issue #39.9)."""
from __future__ import annotations

import io
import struct
import subprocess
import sys

import pytest

from rigreplay.decoders.can_frames import TruncatedLogWarning
from rigreplay.decoders.mcap_log import read_mcap

from ..conftest import SAMPLES

MAGIC = b"\x89MCAP0\r\n"
CHUNK = 0x06
BOMB_ZEROS = 128 << 20  # far beyond what the chunk declares (the limit is its size + 1 MiB)


def _records(data: bytes):
    p = len(MAGIC)
    while p + 9 <= len(data):
        op, n = data[p], struct.unpack_from("<Q", data, p + 1)[0]
        yield p, op, data[p + 9:p + 9 + n]
        p += 9 + n


def _inflated(body: bytes) -> bytes:
    import zstandard

    n = struct.unpack_from("<I", body, 28)[0]
    compression = body[32:32 + n].decode()
    data = body[40 + n:]
    assert compression == "zstd", compression  # the sample's writer: mcap's default
    return zstandard.decompress(data, struct.unpack_from("<Q", body, 16)[0])


def _compressed(compression: str, raw: bytes, zeros: int) -> bytes:
    block = bytes(1 << 20)
    if compression == "zstd":
        import zstandard

        out = io.BytesIO()
        with zstandard.ZstdCompressor(level=1).stream_writer(out, closefd=False) as w:
            w.write(raw)
            for _ in range(zeros >> 20):
                w.write(block)
        return out.getvalue()
    import lz4.frame

    c = lz4.frame.LZ4FrameCompressor()
    parts = [c.begin(), c.compress(raw)] + [c.compress(block) for _ in range(zeros >> 20)] + [c.flush()]
    return b"".join(parts)


def _bomb(compression: str, path) -> None:
    """The sample MCAP with its chunk's data replaced: the same records, then zeros, compressed;
    the chunk still declares the records' size (and no CRC)."""
    data = (SAMPLES / "tire2_v10.mcap").read_bytes()
    (at, _, body), = [r for r in _records(data) if r[1] == CHUNK]
    raw = _inflated(body)
    packed = _compressed(compression, raw, BOMB_ZEROS)
    start_end = body[:16]
    new = (start_end + struct.pack("<QI", len(raw), 0) + struct.pack("<I", len(compression)) + compression.encode()
           + struct.pack("<Q", len(packed)) + packed)
    end = at + 9 + len(body)
    path.write_bytes(data[:at] + bytes([CHUNK]) + struct.pack("<Q", len(new)) + new + data[end:])


@pytest.mark.slow
@pytest.mark.parametrize("compression", ["zstd", "lz4"])
def test_a_chunk_bomb_is_cut_at_its_declared_size_and_its_messages_kept(compression, tmp_path):
    bomb = tmp_path / f"bomb_{compression}.mcap"
    _bomb(compression, bomb)
    assert bomb.stat().st_size < 8 << 20  # hundreds of MB inflated, a few MB on disk
    full = read_mcap(SAMPLES / "tire2_v10.mcap")
    with pytest.warns(TruncatedLogWarning, match="inflates beyond"):
        got = read_mcap(bomb)
    for topic, frame in full.topics.items():
        assert got.topics[topic].equals(frame)  # every real message, none invented from the zeros
    # the memory: a child reading the bomb peaks near one reading the real file (inflated whole,
    # the bomb alone is 128 MB)
    # (one child: the real file read first, then the bomb; the high-water mark after each)
    code = ("import resource, sys, warnings; warnings.simplefilter('ignore');"
            "from rigreplay.decoders.mcap_log import read_mcap\n"
            "for f in sys.argv[1:]: read_mcap(f); print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)")
    peak = [int(x) for x in subprocess.run([sys.executable, "-c", code, str(SAMPLES / "tire2_v10.mcap"), str(bomb)],
                                           capture_output=True, text=True, check=True).stdout.split()]
    assert peak[1] - peak[0] < 32 << 10  # kB: far below the bomb's size


def test_a_record_declaring_more_than_the_file_holds_is_a_cut(tmp_path):
    """A chunk's header saying 2^60 bytes: read to the end of the file and called cut, its
    records kept (``f.read(2**60)`` alone raises MemoryError)."""
    data = (SAMPLES / "tire2_v10.mcap").read_bytes()
    (at, _, _), = [r for r in _records(data) if r[1] == CHUNK]
    bad = tmp_path / "huge_record.mcap"
    bad.write_bytes(data[:at] + bytes([CHUNK]) + struct.pack("<Q", 1 << 60) + data[at + 9:])
    with pytest.warns(TruncatedLogWarning, match="cut by the end of the file"):
        got = read_mcap(bad)
    for topic, frame in read_mcap(SAMPLES / "tire2_v10.mcap").topics.items():
        assert got.topics[topic].equals(frame)  # the chunk's data are all there: kept
