"""The records of MF4 bus-logging groups read straight from their data blocks, as arrays.

``decoders/mf4_layout.py`` gives the layout (where a group's data starts, where each field lies in a
record); this module follows the data link — a ``##DT`` block, a ``##DZ`` (deflate, or
transposed deflate: python's zlib, the transposition undone by numpy), a ``##DL`` list of them,
an ``##HL`` over a ``##DL`` — and takes each field out of every block as a column (numpy, one
operation per field and block; a transposed block's field is a slice of its columns, so only the
bytes read are untransposed). Blocks inflate in threads (zlib lets go of the GIL).

Assumptions: every data block holds whole records (asammdf's writer cuts its blocks so); a
block that does not is declined (``Declined``: asammdf takes the file). Damage never gives
wrong frames: a data block that is cut by the end of the file, is not a block or does not
inflate to its stated size is skipped (its records are lost, the frames of the other blocks
are kept: the blocks of a list are independent), and a group whose blocks hold fewer records
than it declares says so; ``incomplete`` of the result lists each with its byte in the file.

The frames are python-can's (its MF4Reader: see ``mf4.py``); ``merge_groups`` orders them as
its ``heapq.merge`` of the groups does.
"""
from __future__ import annotations

import dataclasses
import mmap
import os
import struct
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..mf4_layout import Blocks, BusGroup, Declined, Field, read_layout
from .common import RawFrames
from .mf4 import merge_groups, read_mf4

THREADS = min(4, os.cpu_count() or 1)  # blocks inflating at once (zlib lets go of the GIL)
BATCH_RECORDS = 200_000  # about the frames of a batch (whole data blocks: asammdf's are 4 MB)
AHEAD_BLOCKS = 8  # blocks inflating ahead of the batch being handed out (their frames held: ~3 MB each)

ID_MASK = 0x1FFFFFFF
DZ_HEAD = 24  # org block type (2), zip type, reserved, zip parameter (4), org length (8), zipped length (8)


@dataclass(frozen=True)
class Rows:
    """The records of one data block: ``matrix`` is (records, record bytes), or (record bytes,
    records) when ``transposed`` (a transposed DZ as stored: one row per byte of the record)."""
    matrix: np.ndarray
    transposed: bool

    @property
    def n(self) -> int:
        """The number of records in the block."""
        return self.matrix.shape[1 if self.transposed else 0]

    def bytes_of(self, lo: int, hi: int) -> np.ndarray:
        """Bytes ``lo:hi`` of every record, as a (records, hi - lo) view."""
        return self.matrix[lo:hi].T if self.transposed else self.matrix[:, lo:hi]


class Damaged(Exception):
    """A data block that cannot be read (its records are lost); the message says where."""


def data_block_links(b: Blocks, link: int, notes: list[str]) -> list[int]:
    """The data blocks a group's data link leads to, in order (a DL chain under an HL, or one
    block). A list block that cannot be read ends the list there (noted)."""
    if not link:
        return []
    bid, links, _, _ = b.block(link, b"##DT", b"##DZ", b"##DL", b"##HL", b"##DV", b"##DI")
    if bid in (b"##DT", b"##DZ"):
        return [link]
    if bid in (b"##DV", b"##DI"):  # MDF 4.2 column storage
        raise Declined(f"column-oriented data at byte {link}")
    if bid == b"##HL":
        link = links[0]
    out, seen = [], set()
    while link:
        if link in seen:
            raise Declined(f"a loop of data lists at byte {link}")
        seen.add(link)
        try:
            _, links, _, _ = b.block(link, b"##DL")
        except Declined:
            notes.append(f"the data list block at byte {link} is cut or missing (the data after it is lost)")
            break
        out += [x for x in links[1:] if x]
        link = links[0]
    return out


def check_blocks(b: Blocks, links: list[int], record_bytes: int) -> None:
    """``Declined`` unless every data block that can be read at all is one this module reads (a
    DT, or a DZ of a DT by deflate, of whole records): checked from the headers, before any
    frame is handed out. A block that is cut or not a block is left to ``block_rows`` (damage)."""
    for at in links:
        try:
            bid, _, start, end = b.block(at, b"##DT", b"##DZ")
        except Declined:
            continue
        if bid == b"##DZ" and start + DZ_HEAD <= end:
            org, zip_type = bytes(b.raw[start:start + 2]), b.raw[start + 2]
            if org != b"DT" or zip_type not in (0, 1):
                raise Declined(f"the DZ block at byte {at} holds {org!r} zipped by method {zip_type}")
            size = int.from_bytes(b.raw[start + 8:start + 16], "little")
        else:
            size = end - start
        if size % record_bytes:
            raise Declined(f"the data block at byte {at} holds part of a record")


def block_rows(b: Blocks, at: int, record_bytes: int) -> Rows:
    """The records of the data block at ``at``; ``Damaged`` when it cannot be read."""
    try:
        bid, _, start, end = b.block(at, b"##DT", b"##DZ")
    except Declined:
        raise Damaged(f"the data block at byte {at} is cut by the end of the file or is not a block") from None
    if bid == b"##DT":
        body = np.frombuffer(b.raw, np.uint8, end - start, start)
        return Rows(_whole(body, record_bytes, at).reshape(-1, record_bytes), False)
    if start + DZ_HEAD > end:
        raise Damaged(f"the DZ block at byte {at} is too short for its header")
    org = bytes(b.raw[start:start + 2])
    zip_type, param, org_len, zipped = b.raw[start + 2], int.from_bytes(b.raw[start + 4:start + 8], "little"), \
        int.from_bytes(b.raw[start + 8:start + 16], "little"), int.from_bytes(b.raw[start + 16:start + 24], "little")
    if org != b"DT" or zip_type not in (0, 1):
        raise Declined(f"the DZ block at byte {at} holds {org!r} zipped by method {zip_type}")
    if start + DZ_HEAD + zipped > end:
        raise Damaged(f"the DZ block at byte {at} is shorter than its compressed data")
    try:
        flat = zlib.decompress(memoryview(b.raw)[start + DZ_HEAD:start + DZ_HEAD + zipped], bufsize=max(org_len, 1))
    except zlib.error as exc:
        raise Damaged(f"the DZ block at byte {at} does not inflate ({exc})") from None
    if len(flat) != org_len:
        raise Damaged(f"the DZ block at byte {at} inflates to {len(flat)} bytes, not the {org_len} it states")
    body = _whole(np.frombuffer(flat, np.uint8), record_bytes, at)
    if zip_type == 0:
        return Rows(body.reshape(-1, record_bytes), False)
    lines = org_len // param if param else 0
    if param == record_bytes:  # the usual: one stored row per byte of the record
        return Rows(body.reshape(record_bytes, -1), True)
    plain = np.concatenate([body[:lines * param].reshape(param, lines).T.reshape(-1), body[lines * param:]])
    return Rows(plain.reshape(-1, record_bytes), False)


def _whole(body: np.ndarray, record_bytes: int, at: int) -> np.ndarray:
    if body.size % record_bytes:
        raise Declined(f"the data block at byte {at} holds part of a record")
    return body


def uint_of(rows: Rows, f: Field) -> np.ndarray:
    """An unsigned little-endian field of every record, as uint64."""
    cols = rows.bytes_of(f.byte_offset, f.byte_offset + f.n_bytes)
    if f.n_bytes == 1:
        v = cols[:, 0].astype(np.uint64)
    else:
        if f.n_bytes > 8:
            raise Declined(f"a {f.bit_count}-bit field from bit {f.bit_offset}")
        buf = np.zeros((rows.n, 8), np.uint8)
        buf[:, :f.n_bytes] = cols
        v = buf.view("<u8").reshape(-1)
    if f.bit_offset:
        v = v >> np.uint64(f.bit_offset)
    if f.bit_count < 64:
        v = v & np.uint64((1 << f.bit_count) - 1)
    return v


def _times(rows: Rows, g: BusGroup) -> np.ndarray:
    f = g.time
    if f.data_type == 4:
        t = np.ascontiguousarray(rows.bytes_of(f.byte_offset, f.byte_offset + f.n_bytes)).view(
            "<f8" if f.bit_count == 64 else "<f4").reshape(-1).astype(np.float64)
    else:
        t = uint_of(rows, f).astype(np.float64)
    if (g.time_factor, g.time_offset_s) != (1.0, 0.0):  # asammdf's linear conversion: raw * a, then + b
        t = t * g.time_factor
        if g.time_offset_s:
            t += g.time_offset_s
    return t


def block_frames(rows: Rows, g: BusGroup, start_s: float, at: int = 0) -> dict:
    """The frames of one block's records (the block at byte ``at``), as python-can's MF4Reader
    makes them of its group; ``Damaged`` for values no CAN frame has (a DLC beyond 255)."""
    n, fl, kind = rows.n, g.fields, g.kind

    def flag(name, default=False):  # a field the group lacks: python-can's Message default
        return uint_of(rows, fl[name]) != 0 if name in fl else np.full(n, default)

    channel = uint_of(rows, fl["BusChannel"]) if "BusChannel" in fl else None
    if channel is not None and channel.size and int(channel.max()) >= 1 << 62:
        raise Damaged(f"a bus channel number beyond 2**62 in the data block at byte {at}")
    out = {"t_s": _times(rows, g) + start_s,
           "channel": np.full(n, -1, np.int64) if channel is None else channel.astype(np.int64),
           "arbitration_id": ((uint_of(rows, fl["ID"]) & np.uint64(ID_MASK)).astype(np.uint32) if "ID" in fl
                              else np.zeros(n, np.uint32)),
           "is_extended_id": flag("IDE", True), "is_fd": flag("EDL") if kind != "CAN_RemoteFrame" else np.zeros(n, bool),
           "is_remote_frame": flag("RTR") if kind == "CAN_ErrorFrame" else np.full(n, kind == "CAN_RemoteFrame"),
           "is_error_frame": np.full(n, kind == "CAN_ErrorFrame")}
    if kind == "CAN_RemoteFrame":
        dlc = uint_of(rows, fl["DLC"])
        if dlc.size and int(dlc.max()) > 255:
            raise Damaged(f"a remote frame's DLC beyond 255 in the data block at byte {at}")
        out.update(dlc=dlc.astype(np.uint8), length=np.zeros(n, np.int64), data=np.zeros((n, 0), np.uint8))
        return out
    if "DataLength" not in fl or "DataBytes" not in fl:  # an error frame without data
        out.update(dlc=np.zeros(n, np.uint8), length=np.zeros(n, np.int64), data=np.zeros((n, 0), np.uint8))
        return out
    width = fl["DataBytes"].n_bytes
    length = np.minimum(uint_of(rows, fl["DataLength"]), np.uint64(width)).astype(np.int64)
    lo = fl["DataBytes"].byte_offset
    longest = int(length.max()) if n else 0
    out.update(dlc=length.astype(np.uint8), length=length,
               data=np.ascontiguousarray(rows.bytes_of(lo, lo + longest)))
    return out


def concat_blocks(parts: list[dict]) -> dict:
    """One group's block frames as one: the payload matrices padded to the widest."""
    if len(parts) == 1:
        return parts[0]
    out = {k: np.concatenate([p[k] for p in parts]) for k in parts[0] if k != "data"}
    width = max(p["data"].shape[1] for p in parts)
    data = np.zeros((out["t_s"].size, width), np.uint8)
    at = 0
    for p in parts:
        m, w = p["data"].shape
        data[at:at + m, :w] = p["data"]
        at += m
    out["data"] = data
    return out


# ---------------------------------------------------------------- the file's frames


def mf4_batches(raw, path):
    """The frames of the file (``raw`` its bytes, memory-mapped) as an iterator of ``RawFrames``
    batches; one batch of the whole file when its frames are in several groups (their merge needs
    them all) or the direct reader declines it; None when python-can's reader must take it."""
    layout = read_layout(raw)
    if layout is not None and len(layout.groups) == 1:
        g, b, notes = layout.groups[0], Blocks(raw), []
        try:
            links = data_block_links(b, g.data_link, notes)
            check_blocks(b, links, g.record_bytes)
        except (Declined, struct.error, ValueError, OverflowError, IndexError):
            links = None
        if links is not None:
            return _stream(b, g, layout.start_s, links, notes)
    whole = read_mf4(Path(path))  # (the direct reader of the whole file first, then asammdf's)
    return None if whole is None else iter([whole])


def read_direct(path: Path) -> RawFrames | None:
    """The frames of the MF4 file at ``path`` from its blocks, or None when that reader declines it."""
    with open(path, "rb") as f:
        if f.seek(0, 2) < 64:
            return None
        raw = mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ)
    layout = read_layout(raw)
    if layout is None or not layout.groups:
        return None
    b, notes = Blocks(raw), []
    try:
        parts = []
        for g in layout.groups:
            links = data_block_links(b, g.data_link, notes)
            check_blocks(b, links, g.record_bytes)
            got = list(_records(_block_results(b, g, layout.start_s, links), g, notes))
            parts.append(concat_blocks(got) if got else _no_frames(g, layout.start_s))
        frames = merge_groups(parts)
    except (Declined, struct.error, ValueError, OverflowError, IndexError):
        return None
    return dataclasses.replace(frames, incomplete="; ".join(notes)) if notes else frames


def _stream(b: Blocks, g: BusGroup, start_s: float, links: list[int], notes: list[str]):
    """Batches of about ``BATCH_RECORDS`` frames (the first of one block: the decoder starts while
    the next blocks inflate), each with the group's record count as the log's size
    (``expected_frames``: the decoder sizes its columns once); damage noted in a last, empty batch."""
    batch, n, first = [], 0, True
    for part in _records(_block_results(b, g, start_s, links), g, notes):
        batch.append(part)
        n += part["t_s"].size
        if first or n >= BATCH_RECORDS:
            yield _batch(batch, g)
            batch, n, first = [], 0, False
    if batch or first:
        yield _batch(batch or [_no_frames(g, start_s)], g)
    if notes:
        yield dataclasses.replace(_batch([_no_frames(g, start_s)], g), incomplete="; ".join(notes))


def _batch(parts: list[dict], g: BusGroup) -> RawFrames:
    return dataclasses.replace(merge_groups([concat_blocks(parts)]), expected_frames=g.cycles)


def _block_results(b: Blocks, g: BusGroup, start_s: float, links: list[int]):
    """Each data block's frames, or why it could not be read (a str), in file order: up to
    ``AHEAD_BLOCKS`` blocks inflating ahead, ``THREADS`` at once."""
    def one(at):
        try:
            return block_frames(block_rows(b, at, g.record_bytes), g, start_s, at)
        except Damaged as exc:
            return str(exc)

    if len(links) < 2 or THREADS < 2:
        yield from map(one, links)
        return
    from collections import deque
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(THREADS, thread_name_prefix="rigreplay-mf4") as pool:
        todo = iter(links)
        pending = deque(pool.submit(one, at) for _, at in zip(range(AHEAD_BLOCKS), todo, strict=False))
        while pending:
            got = pending.popleft().result()
            nxt = next(todo, None)
            if nxt is not None:
                pending.append(pool.submit(one, nxt))
            yield got


def _records(results, g: BusGroup, notes: list[str]):
    """The blocks' frames up to the record count the group declares (python-can reads that many);
    a block that could not be read, and records missing at the end, noted."""
    left = g.cycles
    for r in results:
        if isinstance(r, str):
            notes.append(f"{r} (its records lost)")
            continue
        m = min(left, r["t_s"].size)
        if m:
            yield r if m == r["t_s"].size else {k: v[:m] for k, v in r.items()}
        left -= m
        if not left:
            break
    if left:
        notes.append(f"the {g.kind} channel group at byte {g.cg_at_byte} declares {g.cycles} records, "
                     f"{g.cycles - left} could be read")


def _no_frames(g: BusGroup, start_s: float) -> dict:
    return block_frames(Rows(np.zeros((0, g.record_bytes), np.uint8), False), g, start_s)
