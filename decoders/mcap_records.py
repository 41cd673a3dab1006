"""The records of an MCAP file, read with salvage: chunks opened, decompressed and scanned by a
compiled kernel; consecutive Message records come out as arrays (``MessageBatch``), the other
records as mcap's own record objects. Damage is noted in ``damage`` and the readable part kept
(see ``read_records``)."""
from __future__ import annotations

import struct
from dataclasses import dataclass
from pathlib import Path

import numba as nb
import numpy as np

from ..models.jit_cache import announce_compiling

announce_compiling()  # one line on stderr when kernels start compiling (a cold cache)


@dataclass(frozen=True)
class MessageBatch:
    """Consecutive Message records of a chunk, as arrays; payload i is raw[start[i]:end[i]]."""
    channel_id: np.ndarray
    sequence: np.ndarray
    log_time: np.ndarray  # uint64 ns
    publish_time: np.ndarray
    start: np.ndarray
    end: np.ndarray
    raw: bytes

    def take(self, mask) -> MessageBatch:
        """The messages where ``mask`` is true, as a batch on the same ``raw`` bytes."""
        return MessageBatch(self.channel_id[mask], self.sequence[mask], self.log_time[mask], self.publish_time[mask],
                            self.start[mask], self.end[mask], self.raw)


def read_records(f, path: Path, damage: list):
    """Every record of an MCAP file in file order, chunks opened. Salvages what a damaged file
    still holds: a chunk whose CRC fails or that does not decompress is skipped (and said so in
    ``damage``), a chunk cut by the end of the file gives the records in its readable part, an
    unknown or broken record outside chunks ends the pass there."""
    import io

    from mcap.data_stream import ReadDataStream
    from mcap.opcode import Opcode
    from mcap.records import Channel, Message, Metadata, Schema
    from mcap.stream_reader import read_magic

    readers = {Opcode.SCHEMA: Schema.read, Opcode.CHANNEL: Channel.read, Opcode.METADATA: Metadata.read}
    read_magic(ReadDataStream(f))
    while True:
        head = f.read(9)
        if len(head) < 9:
            damage.append(f"a record header cut at byte {f.tell() - len(head)}" if head
                          else f"the file ends at byte {f.tell()} without its footer (cut)")
            return
        opcode, length = head[0], struct.unpack("<Q", head[1:])[0]
        at = f.tell() - 9
        body = _read_up_to(f, length)
        if opcode == Opcode.FOOTER:
            return
        if opcode == Opcode.CHUNK:
            yield from _chunk_records(body, at, len(body) < length, damage)
        elif opcode in readers or opcode == Opcode.MESSAGE:
            if len(body) < length:
                damage.append(f"a record cut at byte {at} (the file ends)")
                return
            stream = ReadDataStream(io.BytesIO(body))
            yield Message.read(stream, length) if opcode == Opcode.MESSAGE else readers[opcode](stream)
        elif len(body) < length:
            damage.append(f"a record cut at byte {at} (the file ends)")
            return


def _read_up_to(f, n: int, *, piece: int = 16 << 20) -> bytes:
    """``n`` bytes, or what is left of the file: in pieces, so that a record declaring 2^60 bytes
    is not allocated whole (``f.read(n)`` does: MemoryError) but read to the end and found cut."""
    if n <= piece:
        return f.read(n)
    out = []
    while n > 0 and (got := f.read(min(n, piece))):
        out.append(got)
        n -= len(got)
    return b"".join(out)


def _chunk_records(body: bytes, at: int, cut: bool, damage: list):
    import io
    import zlib

    from mcap.data_stream import ReadDataStream
    from mcap.opcode import Opcode
    from mcap.records import Channel, Schema

    try:
        start_ns, end_ns, size, crc, n = struct.unpack_from("<QQQII", body)
        compression = body[32:32 + n].decode()
        (data_len,) = struct.unpack_from("<Q", body, 32 + n)
        data = body[40 + n: 40 + n + data_len]
    except (struct.error, UnicodeDecodeError):
        damage.append(f"an unreadable chunk at byte {at} (skipped)")
        return
    when = f"chunk at byte {at} ({(end_ns - start_ns) / 1e9:.3f} s of messages)"
    raw, broken = _inflate_chunk(compression, data, size, cut)
    damaged = broken or cut
    if broken:
        damage.append(f"{when} does not decompress ({broken}); its readable part kept")
    elif cut:
        damage.append(f"{when} cut by the end of the file; its readable records kept")
    elif crc and zlib.crc32(raw) != crc:
        damaged = True
        damage.append(f"{when} fails its CRC; its messages kept where they decode and lie in its time span")
    readers = {Opcode.SCHEMA: Schema.read, Opcode.CHANNEL: Channel.read}
    buf = np.frombuffer(raw, np.uint8)
    ops, pos, lens, head = _scan_chunk(buf)
    msg_op, other = int(Opcode.MESSAGE), {int(k): v for k, v in readers.items()}
    is_msg = ops == msg_op
    # runs of consecutive message records, and the other records between them, in file order
    edges = np.flatnonzero(np.diff(np.concatenate([[0], is_msg.astype(np.int8), [0]])))
    runs = dict(zip(edges[::2].tolist(), edges[1::2].tolist(), strict=True))
    for i in sorted([*runs, *np.flatnonzero(~is_msg).tolist()]):
        if i in runs:  # a run of messages: one batch
            a, b = i, runs[i]
            if np.any(lens[a:b] < 22):
                damage.append(f"a broken record inside the {when}; the rest of the chunk skipped")
                return
            batch = MessageBatch(head[a:b, 0].astype(np.int64), head[a:b, 1].astype(np.int64), head[a:b, 2],
                                 head[a:b, 3], pos[a:b] + 9 + 22, pos[a:b] + 9 + lens[a:b], raw)
            if damaged:  # a damaged chunk: only messages in its own time span
                batch = batch.take((batch.log_time >= start_ns) & (batch.log_time <= end_ns))
            yield batch
            continue
        read = other.get(int(ops[i]))
        if read is not None:
            content = raw[pos[i] + 9: pos[i] + 9 + lens[i]]
            try:
                yield read(ReadDataStream(io.BytesIO(content)))
            except (struct.error, UnicodeDecodeError, EOFError, ValueError):
                damage.append(f"a broken record inside the {when}; the rest of the chunk skipped")
                return


@nb.njit(cache=True)
def _scan_chunk(buf):
    """(opcode, offset, length, message header) of every record wholly inside a decompressed
    chunk; the header (channel id, sequence, log time, publish time) is filled for messages."""
    n = 0
    p = 0
    size = buf.size
    cap = max(16, size // 20)
    ops = np.empty(cap, np.int64)
    pos = np.empty(cap, np.int64)
    lens = np.empty(cap, np.int64)
    head = np.zeros((cap, 4), np.uint64)
    while p + 9 <= size:
        length = np.uint64(0)
        for k in range(8):
            length |= np.uint64(buf[p + 1 + k]) << np.uint64(8 * k)
        if np.int64(length) < 0 or p + 9 + np.int64(length) > size:
            break
        if n == cap:
            cap *= 2
            ops2, pos2, lens2, head2 = np.empty(cap, np.int64), np.empty(cap, np.int64), np.empty(cap, np.int64), np.zeros((cap, 4), np.uint64)
            ops2[:n], pos2[:n], lens2[:n], head2[:n] = ops[:n], pos[:n], lens[:n], head[:n]
            ops, pos, lens, head = ops2, pos2, lens2, head2
        ops[n] = buf[p]
        pos[n] = p
        lens[n] = np.int64(length)
        if buf[p] == 0x05 and length >= 22:
            q = p + 9
            head[n, 0] = np.uint64(buf[q]) | (np.uint64(buf[q + 1]) << np.uint64(8))
            s = np.uint64(0)
            for k in range(4):
                s |= np.uint64(buf[q + 2 + k]) << np.uint64(8 * k)
            head[n, 1] = s
            for f in range(2):
                v = np.uint64(0)
                for k in range(8):
                    v |= np.uint64(buf[q + 6 + 8 * f + k]) << np.uint64(8 * k)
                head[n, 2 + f] = v
        n += 1
        p += 9 + np.int64(length)
    return ops[:n], pos[:n], lens[:n], head[:n]


# a chunk inflates to the size it declares give or take INFLATE_MARGIN (or twice it), and never
# beyond MAX_INFLATED: more is a compression bomb (zstd turns 1 GB of zeros into ~30 kB), cut there
# (mcap's writer makes 1 MiB chunks; recorders of camera topics a few MiB)
MAX_INFLATED = 256 << 20
INFLATE_MARGIN = 1 << 20
PIECE = 1 << 16  # inflated this much at a time


def inflate_limit(size: int) -> int:
    """The most bytes a chunk declaring ``size`` inflated bytes may inflate to before it is cut
    (twice its size or a margin over it, never beyond ``MAX_INFLATED``)."""
    return min(max(2 * size, size + INFLATE_MARGIN), MAX_INFLATED)


def _inflate_chunk(compression: str, data: bytes, size: int, cut: bool) -> tuple[bytes, str | None]:
    """A chunk's records, and why it did not decompress whole (None: it did). Inflated a piece
    at a time to ``inflate_limit(size)`` bytes at most (a bomb is cut there and said so, never
    allocated whole); a damaged or cut compressed chunk gives what decompresses before the damage."""
    if compression not in ("zstd", "lz4"):
        return data, None
    limit = inflate_limit(size)
    out, n, why = [], 0, None
    try:
        for piece in _pieces(compression, data):
            out.append(piece)
            n += len(piece)
            if n > limit:
                why = f"inflates beyond {limit} bytes though it declares {size}: cut there"
                break
    except Exception as exc:  # zstandard.ZstdError, lz4's RuntimeError, a frame cut short: damaged data
        why = getattr(exc, "what", type(exc).__name__)
    return b"".join(out)[:limit], why


def _pieces(compression: str, data: bytes):
    """The chunk's inflated bytes, PIECE at a time (bounded memory whatever the data say)."""
    if compression == "lz4":
        import lz4.frame

        d = lz4.frame.LZ4FrameDecompressor()
        piece = d.decompress(data, max_length=PIECE)
        while piece:
            yield piece
            if d.eof:
                return
            piece = d.decompress(b"", max_length=PIECE)
        if not d.eof:
            from .errors import CorruptLogError

            raise CorruptLogError("the chunk", "its lz4 frame ends early")
        return
    import io

    import zstandard

    with zstandard.ZstdDecompressor().stream_reader(io.BytesIO(data), read_across_frames=True) as r:
        while piece := r.read(PIECE):
            yield piece
