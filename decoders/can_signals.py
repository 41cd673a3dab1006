"""Layer 2 for CAN: frames (layer 1) + a DBC -> one polars frame of signals per message.

cantools supplies the database model (parsing, messages, signal definitions); the bits are
extracted by ``dbc.decode_frames`` for all frames of a message at once. Frames are matched to
messages by (arbitration id, extended flag) — a DBC marks extended ids with bit 31, which
cantools strips into ``is_extended_frame`` — and, for J1939 messages, by parameter group
number, so any priority and source address match. Unknown ids and frames shorter than the
DBC says are counted and reported, never decoded silently.
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import polars as pl

from .can_frames import payload_matrix
from .dbc import decode_frames
from .errors import DecodeError


class DbcError(DecodeError, ValueError):
    """The DBC file cannot be loaded."""


class DecodeWarning(UserWarning):
    """Frames were left undecoded (unknown id, too short); the counts are in the message."""


def load_dbc(path: str | Path):
    import cantools

    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(2, "No such file or directory", str(path))
    try:
        db = cantools.database.load_file(str(path), strict=False)
    except Exception as exc:  # cantools raises its own ParseError and several builtins
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise DbcError(str(path), f"not a loadable DBC: {first}") from None
    _check_dbc(path, db)
    return db


def _check_dbc(path: Path, db) -> None:
    """What loads but is suspect: signals that overlap (cantools' strict check) and a file that
    looks cut (a message count below the BO_ lines, no final line break)."""
    import warnings

    import cantools

    if path.suffix.lower() != ".dbc":
        return
    text = path.read_bytes()
    try:
        cantools.database.load_file(str(path), strict=True)
    except Exception as exc:  # overlapping or out-of-frame signals
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        warnings.warn(f"{path}: {first} (decoded as written, check the DBC)", DecodeWarning, stacklevel=3)
    declared = sum(1 for line in text.splitlines() if line.lstrip().startswith(b"BO_ "))
    unended = bool(text) and not text.endswith((b"\n", b"\r"))
    if declared > len(db.messages) or unended:
        tail = ", and no line break at its end" if unended else ""
        warnings.warn(f"{path}: {len(db.messages)} messages loaded of {declared} BO_ lines{tail}: the file may be cut",
                      DecodeWarning, stacklevel=3)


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

    messages: dict[str, pl.DataFrame]
    units: dict[str, dict[str, str]]  # message -> signal -> unit as the DBC gives it
    unknown_ids: dict[int, int] = field(default_factory=dict)  # arbitration id -> frames
    short_frames: dict[str, int] = field(default_factory=dict)  # message -> frames too short


def decode_can(frames: pl.DataFrame, db, *, source: str = "", only: set[str] | None = None) -> DecodedLog:
    """Decode all data frames of a CAN frame table (``can_frames.read_frames``) with ``db``."""
    data = frames.filter(~pl.col("is_error_frame") & ~pl.col("is_remote_frame"))
    fid = data["arbitration_id"].to_numpy().astype(np.int64)
    ext = data["is_extended_id"].to_numpy()
    which = np.full(fid.size, -1, np.int64)
    messages = [m for m in db.messages if only is None or m.name in only]
    for k, m in enumerate(messages):
        if _is_j1939(m):
            hit = ext & (pgn_of(fid) == int(pgn_of(np.array([m.frame_id]))[0]))
        else:
            hit = (fid == m.frame_id) & (ext == bool(m.is_extended_frame))
        which[hit & (which < 0)] = k
    out: dict[str, pl.DataFrame] = {}
    units: dict[str, dict[str, str]] = {}
    short: dict[str, int] = {}
    t_all = data["t_s"].to_numpy()
    payload_all, length_all = payload_matrix(data)  # once; each message takes its rows
    for k, m in enumerate(messages):
        rows = np.flatnonzero(which == k)
        if rows.size == 0:
            continue
        dec = decode_frames(m, payload_all[rows], length_all[rows])
        if dec.short_frames:
            short[m.name] = dec.short_frames
        cols = {"t_s": t_all[rows]}
        cols.update(dec.signals)
        out[m.name] = pl.DataFrame(cols)
        units[m.name] = {s.name: s.unit or "" for s in m.signals}
    unknown: dict[int, int] = {}
    if only is None and (which < 0).any():
        ids, counts = np.unique(fid[which < 0], return_counts=True)
        unknown = dict(zip(ids.tolist(), counts.tolist(), strict=True))
    if unknown:
        shown = ", ".join(f"0x{i:X} ({c})" for i, c in list(unknown.items())[:8])
        warnings.warn(f"{source}: {sum(unknown.values())} frames with ids not in the DBC: {shown}"
                      f"{' ...' if len(unknown) > 8 else ''}", DecodeWarning, stacklevel=2)
    if short:
        warnings.warn(f"{source}: frames shorter than the DBC says, signals left NaN: "
                      + ", ".join(f"{k} ({v})" for k, v in short.items()), DecodeWarning, stacklevel=2)
    return DecodedLog(out, units, unknown, short)
