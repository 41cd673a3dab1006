"""Layer 2 for CAN: frames (layer 1) + a DBC -> one polars frame of signals per message.

cantools supplies the database model (parsing, messages, signal definitions); the bits are
extracted by ``dbc.decode_frames`` for all frames of a message at once. Frames are matched to
messages by (arbitration id, extended flag) — a DBC marks extended ids with bit 31, which
cantools strips into ``is_extended_frame`` — and, for J1939 messages, by parameter group
number, so any priority and source address match. Unknown ids and frames shorter than the
DBC says are counted and reported, never decoded silently.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import polars as pl

from .fast_can.common import RawFrames
from .dbc import decode_frames, signal_range
from .errors import DecodeError
from .notes import note


class DbcError(DecodeError, ValueError):
    """The DBC file cannot be loaded."""


class DecodeWarning(UserWarning):
    """Frames were left undecoded (unknown id, too short); the counts are in the message."""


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
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise DbcError(str(path), f"not a loadable DBC: {first}") from None
    _check_dbc(path, db, raw, text, fmt)
    return db


def _check_dbc(path: Path, db, raw: bytes, text: str, fmt: str | None) -> None:
    """What loads but is suspect: signals that overlap (cantools' strict check), a file that looks
    cut (a message count below the BO_ lines, no final line break), and signals whose scale is 0
    or not finite (every value would be the offset: they are left empty, never decoded to a
    constant)."""
    _check_scales(path, db)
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


class _Columns:
    """One message's decoded columns, batch after batch, in arrays sized once from the log's
    expected frame count (when its reader knows it) and grown by half when short: no list of
    pieces to join at the end, and the heap is not strewn with them."""

    def __init__(self):
        self.cols: dict[str, np.ndarray] = {}
        self.n = 0

    def append(self, cols: dict[str, np.ndarray], *, expected: int = 0) -> None:
        m = next(iter(cols.values())).size
        if not self.cols:
            cap = max(int(expected * 1.02) + 1024, m)
            self.cols = {k: np.empty(cap, v.dtype) for k, v in cols.items()}
        cap = next(iter(self.cols.values())).size
        if self.n + m > cap:
            cap = max(int(cap * 1.5), self.n + m)
            self.cols = {k: np.concatenate([v[:self.n], np.empty(cap - self.n, v.dtype)]) for k, v in self.cols.items()}
        for k, v in cols.items():
            self.cols[k][self.n:self.n + m] = v
        self.n += m

    def arrays(self) -> dict[str, np.ndarray]:
        """The columns cut to length (copied only when well over size)."""
        out = {}
        for k in list(self.cols):
            v = self.cols.pop(k)
            out[k] = v[:self.n].copy() if v.size > 1.25 * self.n + 1024 else v[:self.n]
        return out


@dataclass(frozen=True)
class _Prepared:
    """One batch, matched and gathered: frames per message present, per decoded message
    (index, t_s, payload matrix, lengths, expected frames of the whole log), unknown ids."""

    present: dict[str, int]
    parts: list
    unknown: tuple | None


class SignalDecoder:
    """Decodes CAN frames with a DBC a batch of ``RawFrames`` at a time (``add``), so a log of any
    length streams through; ``result`` joins the batches. ``wanted`` (message -> signal names, or
    None for all of them) keeps only what the caller uses; unknown ids are counted against the
    whole DBC either way."""

    def __init__(self, db, *, source: str = "", wanted: dict[str, set[str] | None] | None = None):
        self.source, self.messages = source, list(db.messages)
        self.wanted = wanted
        self.pgn = [int(pgn_of(np.array([m.frame_id]))[0]) if _is_j1939(m) else -1 for m in self.messages]
        self.j1939 = [k for k, p in enumerate(self.pgn) if p >= 0]
        # (id | extended << 32) of the plain messages, sorted, and the message each key is; the
        # first message of a duplicated key wins (as the DBC order had it)
        plain = [(m.frame_id | (int(bool(m.is_extended_frame)) << 32), k) for k, m in enumerate(self.messages)
                 if self.pgn[k] < 0]
        first = dict(reversed(plain))
        self.keys = np.array(sorted(first), np.int64)
        self.key_message = np.array([first[k] for k in sorted(first)], np.int64)
        self.pieces: dict[str, _Columns] = {}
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
        """A batch matched to the DBC and gathered per message (no state touched: a prefetching
        thread may run it while ``add_prepared`` decodes the batch before)."""
        from .can_frames import matrix_of

        data = np.flatnonzero(~raw.is_error_frame & ~raw.is_remote_frame)
        fid = raw.arbitration_id[data].astype(np.int64)
        which = self._match(fid, raw.is_extended_id[data])
        payload_all, length_all = matrix_of(raw.payload, raw.offsets, data, view=True)  # once; messages take rows
        present, parts = {}, []
        for k, m in enumerate(self.messages):
            rows = np.flatnonzero(which == k)
            if rows.size == 0:
                continue
            present[m.name] = rows.size
            keep = None if self.wanted is None else self.wanted.get(m.name, ())
            if keep is None or keep:
                share = rows.size / max(raw.t_s.size, 1) * (raw.expected_frames or 0)  # this message's frames, about
                parts.append((k, raw.t_s[data[rows]], payload_all[rows], length_all[rows], int(share)))
        unknown = np.unique(fid[which < 0], return_counts=True) if (which < 0).any() else None
        return _Prepared(present, parts, unknown)

    def add(self, raw: RawFrames) -> None:
        self.add_prepared(self.prepare(raw))

    def add_prepared(self, batch: _Prepared) -> None:
        for name, n in batch.present.items():
            self.present[name] = self.present.get(name, 0) + n
        for k, t_s, payload, length, expected in batch.parts:
            m = self.messages[k]
            keep = None if self.wanted is None else self.wanted.get(m.name, ())
            dec = decode_frames(m, payload, length)
            if dec.short_frames:
                self.short[m.name] = self.short.get(m.name, 0) + dec.short_frames
            cols = {"t_s": t_s}
            cols.update((name, v) for name, v in dec.signals.items() if keep is None or name in keep)
            self.pieces.setdefault(m.name, _Columns()).append(cols, expected=expected)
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
        return DecodedLog(out, units, dict(self.unknown), dict(self.short), dict(self.present), ranges)


def decode_can(frames, db, *, source: str = "", wanted: dict[str, set[str] | None] | None = None,
               as_arrays: bool = False, ahead: bool = False) -> DecodedLog:
    """Decode all data frames of a CAN frame table (a polars frame from ``can_frames.read_frames``,
    one ``RawFrames`` or an iterable of ``RawFrames`` batches) with ``db``; ``wanted`` and
    ``as_arrays`` as for ``SignalDecoder``; ``ahead``: the next batches are read, matched and
    gathered in a thread while this one decodes (``prefetch``)."""
    from .can_frames import raw_from_frame

    dec = SignalDecoder(db, source=source, wanted=wanted)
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
