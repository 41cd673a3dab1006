"""MF4 (ASAM MDF 4) files read from their block links alone, without asammdf: the layout of
their CAN bus logging (``read_layout``), and why a file cannot be opened (``unreadable_reason``).

An MDF 4 file is a tree of blocks linked by absolute file offsets: the identification block
(64 bytes at 0), ``##HD`` (start time) -> ``##DG`` data groups -> ``##CG`` channel groups ->
``##CN`` channels (-> ``##CC`` conversion, ``##TX`` name; a structure's members through the
composition link), the group's source ``##SI``, its records in ``##DT`` / ``##DZ`` blocks,
listed by ``##DL`` (and ``##HL``) blocks. ``read_layout`` reads the tree down to the data link
of every CAN bus-event group and describes where each field of a frame lies in a record
(``BusGroup``); ``fast_can/mf4_blocks.py`` reads the records.

It takes what python-can's MF4Reader takes (python-can 4.6 ``can/io/mf4.py``): a channel group
with the bus-event flag, records, a source of bus type CAN, and a ``CAN_DataFrame`` (else
``CAN_ErrorFrame``, else ``CAN_RemoteFrame``) channel whose structure members are the frame's
fields (``CAN_DataFrame.ID``, ``.DataLength``, ``.DataBytes``, ...). It assumes what the
writers it was checked against produce (python-can's MF4Writer through asammdf, MDF 4.10) and
declines — ``None``, so that asammdf or python-can takes the file — anything else: an
unfinalised file, MDF 3, a data group of several channel groups (record ids), a remote master,
invalidation bytes, a field that is not an unsigned little-endian integer or a plain byte array
of at most 64 bytes, a conversion other than the identity on a field (linear on the time), VLSD
(``##SD``) or nested members, a link that leads outside the file or to something that is not
the block it should be.

Loggers and python-can's ``MF4Writer`` write the data blocks first and the channel layout when
the file is closed, at its end: a file cut short keeps (part of) its data but loses the layout
that says how to read the records. Then nothing can be read, and ``unreadable_reason`` says so
precisely instead of repeating the library's "seek" error (``layout_cut_reason``: the same sentence
from the links that name the groups and channels alone, before any other reader is tried).
"""
from __future__ import annotations

import datetime as dt
import struct
from dataclasses import dataclass, field
from pathlib import Path

KINDS = ("CAN_DataFrame", "CAN_ErrorFrame", "CAN_RemoteFrame")  # python-can's order of preference
FIELDS = ("BusChannel", "ID", "IDE", "DLC", "DataLength", "DataBytes", "EDL", "RTR")  # the members read
ID_BYTES = 64  # the identification block, before ##HD
MAX_PAYLOAD_BYTES = 64  # CAN FD
HEAD = struct.Struct("<4s4xQQ")  # block id, length, link count
CG_BUS_EVENT, CG_REMOTE_MASTER, CG_VLSD = 1 << 1, 1 << 3, 1 << 0
SOURCE_BUS, BUS_TYPE_CAN = 2, 2
CN_VALUE, CN_MASTER, CN_VIRTUAL_MASTER = 0, 2, 3
DT_UINT_LE, DT_REAL_LE, DT_BYTES = 0, 4, 10
CC_IDENTITY, CC_LINEAR = 0, 1


class Declined(Exception):
    """The file holds something this reader does not read: asammdf or python-can takes it."""


@dataclass(frozen=True)
class Field:
    """Where one value of a record lies: ``bit_count`` bits from bit ``bit_offset`` of byte
    ``byte_offset`` (little-endian), of MDF data type ``data_type``."""
    byte_offset: int
    bit_offset: int
    bit_count: int
    data_type: int

    @property
    def n_bytes(self) -> int:
        """The bytes from ``byte_offset`` the value spans."""
        return (self.bit_offset + self.bit_count + 7) // 8


@dataclass(frozen=True)
class BusGroup:
    """One CAN bus-event channel group: which frames (``kind``), how long a record is, how many
    there are, where its data blocks start, and its fields (``time`` with its linear conversion)."""
    kind: str
    cg_at_byte: int
    record_bytes: int
    cycles: int
    data_link: int
    time: Field
    time_factor: float
    time_offset_s: float
    fields: dict[str, Field] = field(default_factory=dict)


@dataclass(frozen=True)
class Layout:
    """The file's start time (as python-can's reader computes it, seconds since the epoch) and its
    CAN bus-event groups, in file order."""
    start_s: float
    groups: tuple[BusGroup, ...]


class Blocks:
    """Blocks of a file's bytes (a ``bytes`` or an mmap), checked as they are read."""

    def __init__(self, raw) -> None:
        self.raw, self.size = raw, len(raw)

    def block(self, at: int, *expect: bytes) -> tuple[bytes, list[int], int, int]:
        """(id, links, data start, block end) of the block at ``at``; ``Declined`` if it is not
        all in the file or its id is not one of ``expect``."""
        if at <= 0 or at + HEAD.size > self.size:
            raise Declined(f"link to byte {at} outside the file")
        bid, length, n_links = HEAD.unpack_from(self.raw, at)
        if (expect and bid not in expect) or at + length > self.size or HEAD.size + 8 * n_links > length:
            raise Declined(f"no {expect} block at byte {at}")
        return bid, list(struct.unpack_from(f"<{n_links}Q", self.raw, at + HEAD.size)), at + HEAD.size + 8 * n_links, \
            at + length

    def text(self, at: int) -> str | None:
        """The text of the ``##TX`` block at ``at`` (up to its first NUL), None for a null link;
        ``Declined`` if no such block is there."""
        if not at:
            return None
        _, _, start, end = self.block(at, b"##TX")
        return bytes(self.raw[start:end]).split(b"\0", 1)[0].decode("utf-8", "replace")

    def chain(self, at: int, *expect: bytes, next_link: int = 0):
        """The blocks of a linked list (``next_link``: the index of the link to the next one)."""
        seen = set()
        while at:
            if at in seen:
                raise Declined(f"a loop of links at byte {at}")
            seen.add(at)
            got = self.block(at, *expect)
            yield at, got
            at = got[1][next_link]


def read_layout(raw) -> Layout | None:
    """The bus-logging layout of an MDF 4 file's bytes, or None when this reader declines it."""
    try:
        return _layout(Blocks(raw))
    except (Declined, struct.error, ValueError, OverflowError, OSError, IndexError):
        return None


def _layout(b: Blocks) -> Layout:
    raw = b.raw
    if b.size < ID_BYTES or bytes(raw[:8]) != b"MDF     ":  # "UnFinMF ": counts and lengths may be stale
        raise Declined("not a finalised MDF file")
    version = struct.unpack_from("<H", raw, 28)[0]
    unfinished = struct.unpack_from("<HH", raw, 60)
    if not 400 <= version < 500 or any(unfinished):
        raise Declined(f"MDF version {version}")
    _, hd_links, hd_data, _ = b.block(ID_BYTES, b"##HD")
    groups = []
    for dg_at, (_, dg_links, dg_data, _) in b.chain(hd_links[0], b"##DG"):
        cgs = list(b.chain(dg_links[1], b"##CG"))
        if not cgs:
            continue
        rec_id_size = raw[dg_data]
        if len(cgs) > 1 or rec_id_size:  # records of several groups mixed (unsorted): asammdf sorts them
            if any(_bus_can(b, links, data) for _, (_, links, data, _) in cgs):
                raise Declined(f"unsorted data group at byte {dg_at}")
            continue
        cg_at, (_, cg_links, cg_data, _) = cgs[0]
        if _bus_can(b, cg_links, cg_data):
            group = _group(b, cg_at, cg_links, cg_data, dg_links[2])
            if group is not None:
                groups.append(group)
    return Layout(_start_s(raw, hd_data), tuple(groups))


def _start_s(raw, hd_data: int) -> float:
    """python-can's ``mdf.header.start_time.timestamp()``: asammdf's datetime of the header's
    nanoseconds (local time when the header says so), to the microsecond."""
    ns, tz_min, dst_min, flags = struct.unpack_from("<QhhB", raw, hd_data)
    if flags & 1:  # local time: a naive datetime, which .timestamp() reads in this machine's zone
        return dt.datetime.fromtimestamp(ns / 10**9, dt.timezone.utc).replace(tzinfo=None).timestamp()
    return dt.datetime.fromtimestamp(ns / 10**9, dt.timezone(dt.timedelta(minutes=tz_min + dst_min))).timestamp()


def _bus_can(b: Blocks, cg_links: list[int], cg_data: int) -> bool:
    """python-can's test of a group: bus-event flag, records, a bus source (its ``&``) of type CAN."""
    _, cycles, flags = struct.unpack_from("<QQH", b.raw, cg_data)
    if not flags & CG_BUS_EVENT or cycles == 0 or not cg_links[3]:
        return False
    _, _, si_data, _ = b.block(cg_links[3], b"##SI")
    source_type, bus_type = b.raw[si_data], b.raw[si_data + 1]
    return bool(source_type & SOURCE_BUS) and bus_type == BUS_TYPE_CAN


def _group(b: Blocks, cg_at: int, cg_links: list[int], cg_data: int, data_link: int) -> BusGroup | None:
    _, cycles, flags, _sep, data_bytes, inval_bytes = struct.unpack_from("<QQHH4xII", b.raw, cg_data)
    if flags & (CG_REMOTE_MASTER | CG_VLSD) or inval_bytes:
        raise Declined(f"channel group at byte {cg_at}: flags {flags:#x}, {inval_bytes} invalidation bytes")
    top = {}
    time = None
    for cn_at, (_, links, data, _) in b.chain(cg_links[1], b"##CN"):
        cn_type = b.raw[data]
        if cn_type in (CN_MASTER, CN_VIRTUAL_MASTER):
            if time is not None:
                raise Declined(f"two masters in the group at byte {cg_at}")
            time = (_field(b, data, cn_at), _time_conversion(b, links[4], cn_at), cn_type)
        name = b.text(links[2])
        if name in KINDS:
            if name in top:
                raise Declined(f"two {name} channels in the group at byte {cg_at}")
            top[name] = (cn_at, links, data)
    kind = next((k for k in KINDS if k in top), None)
    if kind is None:  # python-can skips a CAN group without frames it knows
        return None
    if time is None or time[2] != CN_MASTER:
        raise Declined(f"no time channel in the group at byte {cg_at}")
    t_field, (factor, offset), _ = time
    if not ((t_field.data_type == DT_REAL_LE and t_field.bit_count in (32, 64) and t_field.bit_offset == 0)
            or (t_field.data_type == DT_UINT_LE and t_field.n_bytes <= 8)):
        raise Declined(f"time channel of data type {t_field.data_type}")
    fields = _members(b, kind, *top[kind], data_bytes)
    return BusGroup(kind, cg_at, data_bytes, cycles, data_link, t_field, factor, offset, fields)


def _field(b: Blocks, cn_data: int, cn_at: int) -> Field:
    cn_type, _sync, data_type, bit_offset, byte_offset, bit_count = struct.unpack_from("<BBBBII", b.raw, cn_data)
    if cn_type not in (CN_VALUE, CN_MASTER) or bit_count == 0:
        raise Declined(f"channel at byte {cn_at} of type {cn_type}")
    return Field(byte_offset, bit_offset, bit_count, data_type)


def _time_conversion(b: Blocks, cc_at: int, cn_at: int) -> tuple[float, float]:
    """(factor, offset) of the time channel's conversion: identity or linear."""
    if not cc_at:
        return 1.0, 0.0
    cc_type, val_count, values = _conversion(b, cc_at)
    if cc_type == CC_IDENTITY:
        return 1.0, 0.0
    if cc_type == CC_LINEAR and val_count >= 2:
        return values[1], values[0]  # phys = P2 * raw + P1
    raise Declined(f"time channel at byte {cn_at} with a conversion of type {cc_type}")


def _conversion(b: Blocks, cc_at: int) -> tuple[int, int, tuple[float, ...]]:
    _, _, data, end = b.block(cc_at, b"##CC")
    cc_type = b.raw[data]
    val_count = struct.unpack_from("<H", b.raw, data + 6)[0]
    if data + 24 + 8 * val_count > end:
        raise Declined(f"conversion at byte {cc_at} cut")
    return cc_type, val_count, struct.unpack_from(f"<{val_count}d", b.raw, data + 24)


def _members(b: Blocks, kind: str, cn_at: int, links: list[int], data: int, record_bytes: int) -> dict[str, Field]:
    """The structure members of the ``kind`` channel that python-can reads, by their short name."""
    parent = _field(b, data, cn_at)
    if parent.data_type != DT_BYTES or not links[1]:
        raise Declined(f"{kind} at byte {cn_at} is not a structure")
    lo, hi = parent.byte_offset, parent.byte_offset + parent.n_bytes
    if hi > record_bytes:
        raise Declined(f"{kind} at byte {cn_at} is longer than the record")
    out = {}
    for at, (bid, m_links, m_data, _) in b.chain(links[1], b"##CN", b"##CA"):
        if bid != b"##CN":
            raise Declined(f"{kind} at byte {cn_at} is an array")
        name = b.text(m_links[2]) or ""
        short = name[len(kind) + 1:] if name.startswith(kind + ".") else None
        if short not in FIELDS:
            continue
        if short in out or m_links[1]:
            raise Declined(f"member {name} at byte {at} repeated or nested")
        f = _field(b, m_data, at)
        if f.byte_offset < lo or f.byte_offset + f.n_bytes > hi:
            raise Declined(f"member {name} at byte {at} outside its structure")
        if short == "DataBytes":
            if f.data_type != DT_BYTES or f.bit_offset or f.bit_count % 8 or f.bit_count > 8 * MAX_PAYLOAD_BYTES:
                raise Declined(f"member {name} at byte {at} of data type {f.data_type}")
        elif f.data_type != DT_UINT_LE or f.n_bytes > 8:
            raise Declined(f"member {name} at byte {at} of data type {f.data_type}")
        if m_links[4]:
            cc_type, _, values = _conversion(b, m_links[4])
            if not (cc_type == CC_IDENTITY or (cc_type == CC_LINEAR and tuple(values[:2]) == (0.0, 1.0))):
                raise Declined(f"member {name} at byte {at} with a conversion of type {cc_type}")
        out[short] = f
    needed = {"CAN_DataFrame": ("ID", "DataLength", "DataBytes"), "CAN_RemoteFrame": ("ID", "DLC"),
              "CAN_ErrorFrame": ()}[kind]
    if any(n not in out for n in needed):  # python-can's reader fails on such a group: so does asammdf's route
        raise Declined(f"{kind} at byte {cn_at} without {needed}")
    return out


# ------------------------------------------------------------- why a file cannot be opened

ID_SIZE = 64  # the identification block before ##HD (MDF 4.x, section 5.3 of the standard)
HEADER = 24  # id (4), reserved (4), length (8), link count (8)


def _block(raw: bytes, at: int) -> tuple[bytes, list[int]] | None:
    """(block id, links) of the block at offset ``at``, or None if it is not all in ``raw``."""
    if at + HEADER > len(raw):
        return None
    bid = raw[at: at + 4]
    length, n_links = struct.unpack_from("<QQ", raw, at + 8)
    if not bid.startswith(b"##") or at + length > len(raw) or n_links > 1 << 16:
        return None
    return bid, list(struct.unpack_from(f"<{n_links}Q", raw, at + HEADER))


# the links that say which groups and channels a file has (HD: first DG; DG: next DG, first CG; CG:
# next CG, first CN; CN: next CN, its composition): past the end of the file, the layout of some
# group is gone, and neither this reader nor asammdf (which reads every one of them on opening)
# can read the file. A data block's link past the end is not one of them (its records may be read).
STRUCTURE = {b"##HD": (0,), b"##DG": (0, 1), b"##CG": (0, 1), b"##CN": (0, 1)}


def layout_cut_reason(raw) -> str | None:
    """``unreadable_reason``'s sentence when a structural link (``STRUCTURE``) of the file's bytes
    leads past their end (the file was cut before its channel layout); None otherwise."""
    if bytes(raw[:4]) != b"MDF ":
        return None
    got = _first_broken_link(raw, lambda bid, links: [links[i] for i in STRUCTURE.get(bid, ()) if i < len(links)])
    return got[0] if got is not None and got[1] else None


def unreadable_reason(path: Path) -> str | None:
    """A sentence on what is missing when block links of ``path`` lead past its end or to
    something that is not a block; None if every link from the header is intact (then the
    reason is elsewhere)."""
    raw = Path(path).read_bytes()
    if not raw.startswith(b"MDF "):
        return None
    got = _first_broken_link(raw, lambda bid, links: links)
    return None if got is None else got[0]


def _first_broken_link(raw, follow) -> tuple[str, bool] | None:
    """(a sentence, whether it leads past the end) for the first link, breadth first from ##HD,
    of those ``follow(block id, links)`` names, that leads past the end of ``raw`` or to something
    that is not a block; None if they are all intact."""
    size = len(raw)
    if _block(raw, ID_SIZE) is None:
        return f"the header block at byte {ID_SIZE} is cut (the file ends at byte {size})", True
    seen, todo = {ID_SIZE}, [ID_SIZE]
    while todo:  # breadth first from ##HD: the layout blocks come before the data they describe
        at = todo.pop(0)
        bid, links = _block(raw, at)
        for to in follow(bid, links):
            if not to or to in seen:
                continue
            if _block(raw, to) is None:
                if to + HEADER > size or to + struct.unpack_from("<Q", raw, to + 8)[0] > size:
                    return (f"the {bid.decode(errors='replace')} block at byte {at} links to byte {to}, past the "
                            f"end of the file (byte {size}): MDF 4 writers store the channel layout after the data, "
                            "so a cut file keeps records without the description needed to read them"), True
                return f"the {bid.decode(errors='replace')} block at byte {at} links to byte {to}, which holds no block", \
                    False
            seen.add(to)
            todo.append(to)
    return None
