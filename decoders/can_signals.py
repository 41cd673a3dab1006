"""Layer 2 for CAN: frames (layer 1) + a DBC -> one polars frame of signals per message.

cantools supplies the database model (parsing, messages, signal definitions); the bits are
extracted by the compiled pass of ``dbc_kernel`` for all frames of a message at once, straight
from a batch's bytes into the decoded log's columns. Frames are matched to
messages by (arbitration id, extended flag) — a DBC marks extended ids with bit 31, which
cantools strips into ``is_extended_frame`` — and, for J1939 messages, by parameter group
number, so any priority and source address match. Unknown ids and frames shorter than the
DBC says are counted and reported, never decoded silently.
"""
from __future__ import annotations

import contextlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import polars as pl

from .fast_can.common import RawFrames
from .dbc import signal_range
from .dbc_kernel import decode_into, group_by_message, layout_of
from .notes import note
from .time_filter import StepTally, inside
from .errors import DbcError, DecodeWarning


DBC_FORMATS = {".dbc": ("dbc", "cp1252"), ".kcd": ("kcd", "utf-8"), ".sym": ("sym", "utf-8"),
               ".arxml": ("arxml", "utf-8"), ".cdd": ("cdd", "utf-8")}  # suffix -> (cantools format, encoding)


def _load_text(text: str, fmt: str | None, *, strict: bool):
    from .cantools_db import cantools_database  # cantools' parser alone: not python-can, asammdf, pandas

    return cantools_database().load_string(text, database_format=fmt, strict=strict)


def load_dbc(path: str | Path):
    """A CAN database (DBC, or any format cantools reads by suffix), read through ``safe_io`` (a
    FIFO, a device or a huge file is refused, never read) and checked (``_check_dbc``)."""
    from .safe_io import read_bytes_checked

    path = Path(path)
    raw = read_bytes_checked(path, what="DBC")
    fmt, encoding = DBC_FORMATS.get(path.suffix.lower(), (None, "utf-8"))
    text = raw.decode(encoding, errors="replace")  # as cantools' load_file reads it
    try:
        db = _load_text(text, fmt, strict=False)
    except Exception as exc:  # cantools raises its own ParseError and several builtins
        raise DbcError(str(path), f"not a loadable DBC: {_position_only(exc)}") from None
    _check_dbc(path, db, raw, text, fmt)
    return db


def _position_only(exc: BaseException) -> str:
    """The parser's complaint without the file's own text: where it stopped (line, column), never
    what stands there (a file a log's manifest named may be anything: a key file, the environment)."""
    import re

    msg = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
    where = re.search(r"line (\d+), column (\d+)", msg)
    if where:
        return f"invalid syntax at line {where[1]}, column {where[2]}"
    return re.sub(r"[\"'].*$", "", msg)[:80].strip() or type(exc).__name__


def _check_dbc(path: Path, db, raw: bytes, text: str, fmt: str | None) -> None:
    """What loads but is suspect: signals that overlap (cantools' strict check), a file that looks
    cut (a message count below the BO_ lines, no final line break), and signals whose scale is 0
    or not finite (every value would be the offset: they are left empty, never decoded to a
    constant), signals or messages named twice (the first definition kept)."""
    _check_names(path, db)
    _check_scales(path, db)
    _check_fields(path, db)
    if path.suffix.lower() != ".dbc":
        return
    try:
        _load_text(text, fmt, strict=True)
    except Exception as exc:  # overlapping or out-of-frame signals
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        note(f"{path}: {first} (decoded as written, check the DBC)", DecodeWarning, stacklevel=3)
    declared = sum(1 for line in raw.splitlines() if line.lstrip().startswith(b"BO_ "))
    unended = bool(raw) and not raw.endswith((b"\n", b"\r"))
    if declared > len(db.messages) or unended:
        tail = ", and no line break at its end" if unended else ""
        note(f"{path}: {len(db.messages)} messages loaded of {declared} BO_ lines{tail}: the file may be cut",
                      DecodeWarning, stacklevel=3)


def _check_names(path: Path, db) -> None:
    """A message that lists a signal twice (or a DBC that names two messages alike) is ambiguous:
    which definition did the logger mean? The first in cantools' order is kept (its signals sorted
    by start bit: the lowest start bit) and the others dropped, with a warning naming each, the one
    decoded and whether the definitions differ. Decoded columns are keyed by name, so a second
    definition would otherwise write into the first one's column (or past the decoded block)."""
    said = []
    seen_messages: dict[str, object] = {}
    for m in list(db.messages):
        first = seen_messages.setdefault(m.name, m)
        if first is not m:
            db.messages.remove(m)
            said.append(f"message {m.name} defined twice (0x{first.frame_id:X} kept, 0x{m.frame_id:X} not decoded)")
            continue
        kept: dict[str, object] = {}
        dropped = []
        for sig in m.signals:
            other = kept.setdefault(sig.name, sig)
            if other is not sig:
                same = (other.start, other.length, other.byte_order, other.is_signed, other.scale, other.offset) == (
                    sig.start, sig.length, sig.byte_order, sig.is_signed, sig.scale, sig.offset)
                dropped.append(sig)
                said.append(f"{m.name}.{sig.name} defined twice ({'the same layout' if same else 'different layouts'}:"
                            f" the one from start bit {other.start}, {other.length} bits, decoded)")
        if dropped:
            m.signals[:] = [sig for sig in m.signals if not any(sig is d for d in dropped)]
            with contextlib.suppress(Exception):  # cantools' own codec only (the decode reads the signals list)
                m.refresh(strict=False)
    if said:
        if hasattr(db, "refresh"):
            db.refresh()
        note(f"{path}: {len(said)} name(s) defined twice in the DBC, one definition used (check the DBC): "
             f"{'; '.join(said[:6])}{' ...' if len(said) > 6 else ''}", DecodeWarning, stacklevel=4)


def _check_fields(path: Path, db) -> None:
    """Signals no CAN frame can hold as written (no bits, more than 64, a start past a CAN FD
    frame's 64 bytes, an IEEE float of neither 32 nor 64 bits): left empty, with a warning
    (``dbc_kernel._decodable``), never read."""
    from .dbc_kernel import _decodable

    bad = [f"{m.name}.{s.name} ({s.length} bits from bit {s.start}{', float' if s.is_float else ''})"
           for m in db.messages for s in m.signals if not _decodable(s)]
    if bad:
        note(f"{path}: {len(bad)} signal(s) no frame can hold as written, left empty: {', '.join(bad[:8])}"
             f"{' ...' if len(bad) > 8 else ''}", DecodeWarning, stacklevel=4)


def _check_scales(path: Path, db) -> None:
    import math

    bad = []
    for m in db.messages:
        for s in m.signals:
            scale = s.scale
            if isinstance(scale, (int, float)) and not (math.isfinite(scale) and scale != 0):
                bad.append(f"{m.name}.{s.name} (scale {scale!r})")
                s.scale = math.nan  # decoded as NaN: absent, so a role mapped to it looks elsewhere or fails
    if bad:
        note(f"{path}: {len(bad)} signal(s) with a scale of 0 or not finite, left empty (every value would be "
             f"the offset): {', '.join(bad[:8])}{' ...' if len(bad) > 8 else ''}", DecodeWarning, stacklevel=4)


def pgn_of(frame_id: np.ndarray) -> np.ndarray:
    """J1939 PGN of 29-bit ids (as cantools.j1939.pgn_from_frame_id): EDP, DP, PF, and PS
    only for PDU2 (PF >= 240)."""
    fid = np.asarray(frame_id, np.int64)
    pf = (fid >> 16) & 0xFF
    ps = (fid >> 8) & 0xFF
    dp = (fid >> 24) & 0x3
    return (dp << 16) | (pf << 8) | np.where(pf >= 240, ps, 0)


def _is_j1939(message) -> bool:
    return getattr(message, "protocol", None) == "j1939"


@dataclass(frozen=True)
class DecodedLog:
    """Per message: a frame with ``t_s`` and one Float64 column per signal (NaN = absent)."""

    messages: dict[str, pl.DataFrame]  # (or dicts of numpy columns: ``decode_can(as_arrays=True)``)
    units: dict[str, dict[str, str]]  # message -> signal -> unit as the DBC gives it
    unknown_ids: dict[int, int] = field(default_factory=dict)  # arbitration id -> frames
    short_frames: dict[str, int] = field(default_factory=dict)  # message -> frames too short
    present: dict[str, int] = field(default_factory=dict)  # message -> frames in the log (decoded or not)
    ranges: dict[str, dict[str, tuple[float, float, float]]] = field(default_factory=dict)  # dbc.signal_range
    tallies: dict[str, StepTally] = field(default_factory=dict)  # with ``keep_s``: each kept message's whole-log steps


class _Block:
    """One message's decoded columns (row 0: t_s, then its kept signals), batch after batch, in one
    block sized once from the log's expected frame count (when its reader knows it) and grown by
    half when short; the compiled decode writes into it directly (``dbc_kernel``)."""

    def __init__(self, layout, expected: int, first: int):
        self.layout, self.n = layout, 0
        self.block = np.empty((1 + len(layout.out_names), max(int(expected * 1.02) + 1024, first)))

    def room(self, m: int) -> None:
        cap = self.block.shape[1]
        if self.n + m > cap:
            grown = np.empty((self.block.shape[0], max(int(cap * 1.5), self.n + m)))
            grown[:, :self.n] = self.block[:, :self.n]
            self.block = grown

    def arrays(self) -> dict[str, np.ndarray]:
        """The columns cut to length (copied only when well over size): views of one block."""
        block, n = self.block, self.n
        self.block = None
        if block.shape[1] > 1.25 * n + 1024:
            block = block[:, :n].copy()
        return {name: block[i, :n] for i, name in enumerate(("t_s", *self.layout.out_names))}


@dataclass(frozen=True)
class _Prepared:
    """One batch, matched: frames per message present, per decoded message (index, the batch's
    frames of it, expected frames of the whole log), the batch, unknown ids."""

    present: dict[str, int]
    parts: list
    raw: RawFrames | None
    unknown: tuple | None


class SignalDecoder:
    """Decodes CAN frames with a DBC a batch of ``RawFrames`` at a time (``add``), so a log of any
    length streams through; ``result`` joins the batches. ``wanted`` (message -> signal names, or
    None for all of them) keeps only what the caller uses; unknown ids are counted against the
    whole DBC either way. ``keep_s`` (flat sorted span bounds, log time: ``time_filter.inside``)
    keeps only the frames in those spans, and tallies every kept message's steps over the whole
    log (``tallies``: what its gaps and lost samples are, and its first and last time); ``tally``
    names messages tallied whether decoded or not (a first pass over a long log: every mapped
    message's steps, while only a few are decoded)."""

    def __init__(self, db, *, source: str = "", wanted: dict[str, set[str] | None] | None = None,
                 keep_s: np.ndarray | None = None, tally: frozenset[str] = frozenset()):
        self.source, self.messages = source, list(db.messages)
        self.wanted, self.keep_s, self.tally = wanted, keep_s, tally
        self.tallies: dict[str, StepTally] = {}
        self.pgn = [int(pgn_of(np.array([m.frame_id]))[0]) if _is_j1939(m) else -1 for m in self.messages]
        self.j1939 = [k for k, p in enumerate(self.pgn) if p >= 0]
        # (id | extended << 32) of the plain messages, sorted, and the message each key is; the
        # first message of a duplicated key wins (as the DBC order had it)
        plain = [(m.frame_id | (int(bool(m.is_extended_frame)) << 32), k) for k, m in enumerate(self.messages)
                 if self.pgn[k] < 0]
        first = dict(reversed(plain))
        self.keys = np.array(sorted(first), np.int64)
        self.key_message = np.array([first[k] for k in sorted(first)], np.int64)
        self.pieces: dict[str, _Block] = {}
        self.layouts: dict[str, object] = {}  # message -> its MessageLayout (made once: a live session's
        # window takes the columns every batch, and each batch's block needs the layout again)
        self.unknown: dict[int, int] = {}
        self.short: dict[str, int] = {}
        self.present: dict[str, int] = {}

    def _match(self, fid: np.ndarray, ext: np.ndarray) -> np.ndarray:
        """Index of each frame's message in ``self.messages`` (-1: not in the DBC): plain ids by one
        sorted lookup of (id, extended) keys, J1939 messages by parameter group number."""
        which = np.full(fid.size, -1, np.int64)
        if self.keys.size:
            key = fid | (ext.astype(np.int64) << 32)
            at = np.minimum(np.searchsorted(self.keys, key), self.keys.size - 1)
            hit = self.keys[at] == key
            which[hit] = self.key_message[at[hit]]
        if self.j1939:
            pgn = pgn_of(fid)
            for k in self.j1939:
                which[(which < 0) & ext & (pgn == self.pgn[k])] = k
        return which

    def prepare(self, raw: RawFrames) -> _Prepared:
        """A batch matched to the DBC: each message's frames (no state touched: a prefetching
        thread may run it while ``add_prepared`` decodes the batch before)."""
        grouped, unknown_rows = self._grouped(raw)
        present, parts = {}, []
        for k, m in enumerate(self.messages):
            rows = grouped(k)
            if rows is None:
                continue
            present[m.name] = rows.size
            keep = None if self.wanted is None else self.wanted.get(m.name, ())
            if (keep is None or keep) and self.keep_s is None:
                share = rows.size / max(raw.t_s.size, 1) * (raw.expected_frames or 0)  # this message's frames, about
                parts.append((k, rows, int(share), None))
            elif keep is None or keep:  # the spans only (the block grows as they come); every time tallied
                times = raw.t_s[rows]
                parts.append((k, rows[inside(times, self.keep_s)], 0, times))
            if m.name in self.tally and (self.keep_s is None or not (keep is None or keep)):
                parts.append((k, None, 0, raw.t_s[rows]))  # tallied only (rows None), or decoded whole and tallied
        unknown = None
        if unknown_rows.size:
            unknown = np.unique(raw.arbitration_id[unknown_rows].astype(np.int64), return_counts=True)
        return _Prepared(present, parts, raw if parts else None, unknown)

    def _grouped(self, raw: RawFrames):
        """(message index -> its data frames of the batch in log order, or None when it has none;
        the frames of ids not in the DBC). Plain ids: one compiled pass (``group_by_message``);
        a DBC with J1939 messages (or ids not as uint32): matched by ``_match`` and sorted by numpy."""
        if not self.j1939 and raw.arbitration_id.dtype == np.uint32:
            rows, bounds = group_by_message(
                raw.arbitration_id, raw.is_extended_id.astype(np.bool_, copy=False),
                raw.is_error_frame.astype(np.bool_, copy=False), raw.is_remote_frame.astype(np.bool_, copy=False),
                self.keys, self.key_message, len(self.messages))
            return (lambda k: rows[bounds[k + 1]:bounds[k + 2]] if bounds[k + 2] > bounds[k + 1] else None,
                    rows[bounds[0]:bounds[1]])
        data = np.flatnonzero(~raw.is_error_frame & ~raw.is_remote_frame)
        which = self._match(raw.arbitration_id[data].astype(np.int64), raw.is_extended_id[data])
        # the frames of each message together, in log order (int16: numpy's stable sort is then a radix sort)
        order = np.argsort(which.astype(np.int16) if len(self.messages) < 32767 else which, kind="stable")
        bounds = np.searchsorted(which[order], np.arange(len(self.messages) + 1))
        return (lambda k: data[order[bounds[k]:bounds[k + 1]]] if bounds[k + 1] > bounds[k] else None,
                data[which < 0])

    def add(self, raw: RawFrames) -> None:
        """Decodes one batch of frames: ``prepare`` then ``add_prepared``."""
        self.add_prepared(self.prepare(raw))

    def add_prepared(self, batch: _Prepared) -> None:
        """Decodes a batch ``prepare`` matched into each message's block, tallying the steps of
        the messages tallied, and counts frames too short for their message and ids not in the DBC."""
        for name, n in batch.present.items():
            self.present[name] = self.present.get(name, 0) + n
        raw = batch.raw
        for k, rows, expected, times in batch.parts:
            m = self.messages[k]
            if times is not None:
                self.tallies.setdefault(m.name, StepTally()).add(times)
            if rows is None:
                continue
            piece = self.pieces.get(m.name)
            if piece is None:
                layout = self.layouts.get(m.name)
                if layout is None:
                    keep = None if self.wanted is None else self.wanted.get(m.name, ())
                    layout = self.layouts[m.name] = layout_of(m, None if keep is None else set(keep))
                piece = self.pieces[m.name] = _Block(layout, expected, rows.size)
            piece.room(rows.size)
            short = decode_into(piece.layout, raw.payload, raw.offsets[:-1], raw.offsets[1:], rows, raw.t_s,
                                piece.block, piece.n)
            piece.n += rows.size
            if short:
                self.short[m.name] = self.short.get(m.name, 0) + short
        if batch.unknown is not None:
            for i, c in zip(batch.unknown[0].tolist(), batch.unknown[1].tolist(), strict=True):
                self.unknown[i] = self.unknown.get(i, 0) + c

    def columns(self) -> dict[str, dict[str, np.ndarray]]:
        """message -> t_s and its (kept) signals as numpy arrays, the batches joined (and let go)."""
        return {name: self.pieces.pop(name).arrays() for name in list(self.pieces)}

    def result(self, *, as_arrays: bool = False) -> DecodedLog:
        """The decoded log; with ``as_arrays`` its messages are dicts of numpy columns (no polars copy)."""
        cols = self.columns()
        out = cols if as_arrays else {name: pl.DataFrame(c) for name, c in cols.items()}
        by_name = {m.name: m for m in self.messages}
        units = {n: {s.name: s.unit or "" for s in by_name[n].signals} for n in self.present}
        ranges = {n: {s.name: signal_range(s) for s in by_name[n].signals} for n in self.present}
        if self.unknown:
            shown = ", ".join(f"0x{i:X} ({c})" for i, c in list(self.unknown.items())[:8])
            note(f"{self.source}: {sum(self.unknown.values())} frames with ids not in the DBC: {shown}"
                          f"{' ...' if len(self.unknown) > 8 else ''}", DecodeWarning, stacklevel=3)
        if self.short:
            note(f"{self.source}: frames shorter than the DBC says, signals left NaN: "
                          + ", ".join(f"{k} ({v})" for k, v in self.short.items()), DecodeWarning, stacklevel=3)
        return DecodedLog(out, units, dict(self.unknown), dict(self.short), dict(self.present), ranges,
                          {n: tally.close() for n, tally in self.tallies.items()})


def decode_can(frames, db, *, source: str = "", wanted: dict[str, set[str] | None] | None = None,
               as_arrays: bool = False, ahead: bool = False, keep_s: np.ndarray | None = None) -> DecodedLog:
    """Decode all data frames of a CAN frame table (a polars frame from ``can_frames.read_frames``,
    one ``RawFrames`` or an iterable of ``RawFrames`` batches) with ``db``; ``wanted`` and
    ``as_arrays`` and ``keep_s`` as for ``SignalDecoder``; ``ahead``: the next batches are read, matched and
    gathered in a thread while this one decodes (``prefetch``)."""
    from .can_frames import raw_from_frame

    dec = SignalDecoder(db, source=source, wanted=wanted, keep_s=keep_s)
    if isinstance(frames, pl.DataFrame):
        frames = [raw_from_frame(frames)]
    elif isinstance(frames, RawFrames):
        frames = [frames]
    if ahead:
        from .prefetch import prefetch

        for batch in prefetch(map(dec.prepare, frames)):
            dec.add_prepared(batch)
    else:
        for batch in frames:
            dec.add(batch)
    return dec.result(as_arrays=as_arrays)
