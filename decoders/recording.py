"""Any rig log -> a ``Recording``: the roles of the channel map as SI series, and one frame aligned on
the ring-speed samples, which is what the models and estimators consume.

Flow: log --(can_frames | mcap_log)--> signals --(channels map, units)--> role series
--(align)--> ``Recording.frame`` with ``t_s`` (seconds from the first sample) and one column
per role. Values are interpolated onto the ring timeline only between samples that are
close together; across a gap in a channel (dropped frames, a pause) they are NaN and the gap
is listed in ``Recording.gaps`` — never silently bridged.
"""
from __future__ import annotations

import dataclasses
import json
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import polars as pl

from .align import TimestampWarning, align, clean, steps_of  # noqa: F401  (TimestampWarning: API)
from .can_frames import iter_frames
from .can_signals import decode_can, load_dbc
from .channels import ROLES, ChannelMap, MappingError, Source, load_map, si_factor
from .errors import CorruptLogError, DecodeError, UnsupportedFormatError
from .formats import LogFormat, format_of, is_log, manifest_path  # noqa: F401  (is_log: part of this module's API)
from .counters import frame_counter
from .heap import release_free_heap
from .notes import note, reading
from .timebase import Jitter, sample_times

BASE_ROLE = "ring_speed_radps"  # the fastest channel: the aligned frame's timeline


@dataclass(frozen=True)
class ChannelInfo:
    """Where one role came from: the source, the unit it was read in (the map's, else the DBC's),
    both of those as given, and the DBC's range in SI (lowest, highest, step; None for MCAP)."""
    source: str
    unit: str
    dbc_unit: str | None
    map_unit: str | None
    limits_si: tuple[float, float, float] | None
    jitter: Jitter | None = None  # its stamps were arrival times and its sample times were rebuilt (timebase.py)


@dataclass(frozen=True)
class Recording:
    """A rig log as the analysis reads it: roles in SI (aligned in ``frame``), sources, metadata, gaps, notes."""
    path: str
    frame: pl.DataFrame  # t_s + one Float64 column per role, on the base role's samples
    series: dict[str, pl.DataFrame]  # role -> its own samples (t_s, value), SI
    sources: dict[str, str]  # role -> where it came from (for labels and errors)
    metadata: dict[str, str]  # tire, rig, test_id, tire_file, rig_file ... (from manifest / MCAP metadata)
    start_epoch_s: float  # log time of t_s = 0 (Unix seconds when the log is absolute)
    gaps: dict[str, np.ndarray] = field(default_factory=dict)  # role -> (n, 2) rows (t from, t to) s
    dropped: dict[str, int] = field(default_factory=dict)  # role -> steps of 1.5..3 periods (a lost sample)
    inputs: tuple[str, ...] = ()  # every file this recording was read from: log, manifest, DBC, channel map
    notes: tuple[str, ...] = ()  # what reading it noticed (damage, dropped or odd samples): decoders/notes.py
    channels: dict[str, ChannelInfo] = field(default_factory=dict)  # role -> where it came from, in detail
    spans: np.ndarray | None = None  # (n, 2) rows (t from, t to) s: only these were read (decoders/spans.py)
    log_duration_s: float | None = None  # with spans: the whole log's duration (the frame ends earlier)

    @property
    def duration_s(self) -> float:
        """The log's length [s] (the whole log's, where only its spans were read)."""
        if self.log_duration_s is not None:
            return self.log_duration_s
        return float(self.frame["t_s"][-1]) if self.frame.height else 0.0


@dataclass
class _Signals:
    """What a log offers: named series with units, and how to list them for an error."""

    can: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)  # message -> t_s + signals
    can_units: dict[str, dict[str, str]] = field(default_factory=dict)
    can_ranges: dict[str, dict[str, tuple[float, float, float]]] = field(default_factory=dict)  # dbc.signal_range
    mcap: dict[str, pl.DataFrame] = field(default_factory=dict)  # topic -> t_s + fields
    metadata: dict[str, str] = field(default_factory=dict)
    inputs: list[str] = field(default_factory=list)  # the files read besides the log (manifest, DBC)

    def get(self, src: Source) -> tuple[np.ndarray, np.ndarray, str | None] | None:
        if src.signal:
            msg, sig = src.signal.split(".", 1)
            table = self.can.get(msg)
            if table is None or sig not in table:
                return None
            return table["t_s"], table[sig], self.can_units[msg].get(sig, "")
        table = self.mcap.get(src.topic)
        if table is None or src.field not in table.columns:
            return None
        return table["t_s"].to_numpy(), table[src.field].cast(pl.Float64).to_numpy(), None

    def range_of(self, src: Source) -> tuple[float, float, float] | None:
        """(lowest, highest, step) the DBC lets a CAN signal say, in the DBC's unit; None for MCAP."""
        if not src.signal:
            return None
        msg, sig = src.signal.split(".", 1)
        return self.can_ranges.get(msg, {}).get(sig)

    def counter(self, src: Source, t: np.ndarray) -> np.ndarray | None:
        """The sample numbers from the message's own frame counter (decoders/counters.py), if any."""
        msg = src.signal.split(".", 1)[0] if src.signal else None
        return frame_counter(self.can.get(msg), self.can_ranges.get(msg, {}), t) if msg else None

    def available(self) -> list[str]:
        out = [f"{m}.{s}" for m, units in self.can_units.items() for s in units]  # every message the log has
        out += [f"{tp} {f}" for tp, t in self.mcap.items() for f in t.columns if f != "t_s"]
        return out


def read_manifest(path: Path) -> dict[str, str]:
    """The log's ``<log>.manifest.json`` (tire, rig, test id, tire/rig file, DBC), {} when absent."""
    from .safe_io import read_text_checked

    side = manifest_path(path)
    if not side.exists():
        return {}
    text = read_text_checked(side, what="manifest")  # never a FIFO, a device or a huge file
    try:
        return {k: str(v) for k, v in json.loads(text).items()}
    except (json.JSONDecodeError, AttributeError, RecursionError) as exc:
        raise DecodeError(str(side), f"manifest is not a JSON object: {str(exc)[:120]}") from None


def _find_dbc(path: Path, dbc: str | Path | None, meta: dict) -> Path:
    """The DBC a CAN log is decoded with (the flag, the manifest's, the one beside the log),
    checked to be a regular file of a DBC's size before anything opens it (``safe_io``)."""
    from .safe_io import MAX_SIDE_FILE_BYTES, check_regular_file, named_beside, other_than_named

    if dbc is not None:
        found = Path(dbc)
        other_than_named(path, meta, "dbc", found, flag="--dbc")  # not the DBC the manifest names: said
    elif meta.get("dbc"):
        found = named_beside(path, meta, "dbc", flag="--dbc")
    else:
        beside = sorted(path.parent.glob("*.dbc"))
        found = beside[0] if len(beside) == 1 else None
    if found is not None:
        if found.exists():
            check_regular_file(found, what="DBC", max_bytes=MAX_SIDE_FILE_BYTES)
        return found
    raise DecodeError(str(path), "a CAN log needs a DBC: pass --dbc FILE (or put one .dbc beside the log, "
                                 "or name it in <log>.manifest.json)")


def _wanted(cmap: ChannelMap) -> dict[str, set[str]]:
    """message -> the signals the channel map can use (only those are decoded and kept)."""
    out: dict[str, set[str]] = {}
    for cands in cmap.roles.values():
        for src in cands:
            if src.signal:
                msg, sig = src.signal.split(".", 1)
                out.setdefault(msg, set()).add(sig)
    return out


def _from_can(path: Path, fmt: LogFormat, dbc, cmap: ChannelMap) -> _Signals:
    meta = read_manifest(path)
    db = load_dbc(_find_dbc(path, dbc, meta))
    # a batch of frames at a time, keeping only the mapped signals: memory stays bounded
    dec = decode_can(iter_frames(path, fmt=fmt), db, source=str(path), wanted=_wanted(cmap), as_arrays=True, ahead=True)
    release_free_heap()  # the batches are gone: their pages go back to the system
    side = manifest_path(path)
    return _Signals(can=dec.messages, can_units=dec.units, can_ranges=dec.ranges, metadata=meta,
                    inputs=[str(side)] * side.exists() + [str(_find_dbc(path, dbc, meta))])


def _from_mcap(path: Path, fmt: LogFormat, dbc, cmap: ChannelMap) -> _Signals:
    from .mcap_log import read_mcap  # (here: a CAN log's read does not import the MCAP reader)

    topics = sorted({s.topic for cands in cmap.roles.values() for s in cands if s.topic})
    # only the mapped topics are decoded, and any topic of raw CAN frames (the DBC's signals)
    log = read_mcap(path, topics=topics or None, with_can=True)
    meta = {k: v for rec in log.metadata.values() for k, v in rec.items()}
    out = _Signals(mcap=dict(log.topics), metadata=meta)
    if log.can_frames is not None and log.can_frames.height:
        dbc_path = _find_dbc(path, dbc, meta)
        dec = decode_can(log.can_frames, load_dbc(dbc_path), source=str(path), wanted=_wanted(cmap),
                         as_arrays=True)
        out.can, out.can_units, out.can_ranges, out.inputs = dec.messages, dec.units, dec.ranges, [str(dbc_path)]
    return out


@dataclass(frozen=True)
class _Roles:
    """The mapped roles of one log, before alignment (log time, SI values)."""

    series: dict[str, tuple[np.ndarray, np.ndarray]]  # role -> (t [s, log time], value [SI])
    sources: dict[str, str]
    metadata: dict[str, str]
    inputs: tuple[str, ...]
    channels: dict[str, ChannelInfo]


def _read_roles(path: Path, fmt: LogFormat | None, dbc, channels) -> _Roles:
    if not path.exists():
        raise FileNotFoundError(2, "No such file or directory", str(path))
    if path.is_dir():
        raise UnsupportedFormatError(str(path), "is a folder, not a log (batch reads folders)")
    fmt = fmt or format_of(path)
    reader = fmt.record.function("signals")  # the family's reader of signals (formats.FAMILIES)
    cmap = channels if isinstance(channels, ChannelMap) else load_map(channels)
    return roles_of(path, reader(path, fmt, dbc, cmap), cmap)


def roles_of(path: Path, sig: _Signals, cmap: ChannelMap) -> _Roles:
    """The map's roles from what a log offers (a file read, or a live bus decoded so far)."""
    series: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    sources: dict[str, str] = {}
    channels: dict[str, ChannelInfo] = {}
    # a decoded CAN column only one source of the map names is ours alone: scaled in place, not copied
    refs = Counter(src.signal for cands in cmap.roles.values() for src in cands if src.signal)
    timed: dict[int, tuple[np.ndarray, Jitter]] = {}  # id(t) -> the sample times
    for role, cands in cmap.roles.items():
        for src in cands:
            got = sig.get(src)
            if got is None:
                continue
            t, v, dbc_unit = got
            unit = src.unit if src.unit is not None else dbc_unit
            factor = si_factor(unit or "", role, f"{cmap.source}: {src.describe()}") * src.sign
            if src.signal and refs[src.signal] == 1 and v.dtype == np.float64:
                v = np.multiply(v, factor, out=v)
            else:
                v = v * factor
            t, v = clean(t, v, role, path)
            if t.size == 0:
                continue  # the signal exists but holds no value: try the next candidate
            t, jit = sample_times(timed, t, f"{path}: {role}", sig.counter(src, t))  # (arrival stamps: timebase.py)
            series[role] = (t, v)
            sources[role] = f"{src.describe()} [{unit}]" if unit else src.describe()
            channels[role] = _channel_info(src, unit or "", dbc_unit, sig.range_of(src), factor,
                                           jit if jit.rebuilt else None)
            break
    _check_roles(path, cmap, series, sig)
    inputs = tuple(dict.fromkeys([str(path), *sig.inputs] + ([str(cmap.source)] if channels is not None else [])))
    return _Roles(series, sources, sig.metadata, inputs, channels)


def _channel_info(src: Source, unit: str, dbc_unit: str | None, rng, factor: float, jitter=None) -> ChannelInfo:
    limits = None
    if rng is not None and np.isfinite(rng[0]) and np.isfinite(rng[1]):
        lo, hi = sorted((rng[0] * factor, rng[1] * factor))
        limits = (lo, hi, rng[2] * abs(factor))
    return ChannelInfo(src.describe(), unit, dbc_unit, src.unit, limits, jitter)


def _check_roles(path: Path, cmap: ChannelMap, series: dict, sig: _Signals) -> None:
    missing = sorted((r for r in cmap.required if r not in series), key=lambda r: r not in cmap.own_roles)
    for role in cmap.own_roles - set(series) - set(cmap.required) - {r for r, c in cmap.roles.items() if not c}:
        note(f"{path}: {role} is mapped in {cmap.source} but the log has none of: "
                      + "; ".join(s.describe() for s in cmap.roles[role]), UserWarning, stacklevel=4)
    if missing:
        role = missing[0]
        tried = "; ".join(s.describe() for s in cmap.roles.get(role, ())) or "nothing (the map has no entry)"
        avail = sig.available()
        if not avail:
            raise MappingError(str(path), f"the analysis needs {role} ({ROLES[role].what}) but no signal of the log "
                                          "could be decoded (no frame matches the DBC, or the log holds none)")
        raise MappingError(str(path), f"the analysis needs {role} ({ROLES[role].what}) but the log has none of: "
                                      f"{tried}. Map it in a channels file (--channels) to one of: "
                                      f"{', '.join(avail[:40])}{' ...' if len(avail) > 40 else ''} "
                                      f"(`rigreplay inspect {path} --propose-map MAP.toml` shows what the log holds and "
                                      "proposes a map; docs/channels.md)")
    if series[BASE_ROLE][0].size < 3:
        raise CorruptLogError(str(path), f"only {series[BASE_ROLE][0].size} {BASE_ROLE} samples: too few to analyze")


@dataclass(frozen=True)
class _Layout:
    """Where the gaps are: per role the sample indices a gap follows, as times, and the lost samples."""

    t0: float
    gap_idx: dict[str, np.ndarray]
    gaps: dict[str, np.ndarray]
    dropped: dict[str, int]


def from_t0(series: dict, t0: float) -> dict:
    """role -> (t - t0, v): each time array shifted once (roles of one message share theirs), in
    place where it is the decoder's own, so the series stay views of the decoded arrays."""
    shifted: dict[int, np.ndarray] = {}
    out = {}
    for role, (t, v) in series.items():
        if id(t) not in shifted:
            shifted[id(t)] = np.subtract(t, t0, out=t) if t.flags.writeable else t - t0
        out[role] = (shifted[id(t)], v)
    return out


def _layout(roles: _Roles) -> tuple[_Roles, _Layout]:
    """The roles with times from the first sample (t0), and where their gaps are. Times are
    shifted in place where the array is the decoder's own (each shared array once): the
    recording's series and frame columns are then views of the decoded arrays, not copies."""
    t0 = min(float(t[0]) for t, _ in roles.series.values() if t.size)
    series = from_t0(roles.series, t0)
    gap_idx, gap_list, dropped = {}, {}, {}
    found = steps_of({id(t): t for t, _ in series.values()})  # roles of one message share their times
    for role, (t, _) in series.items():
        gi, _, lost = found[id(t)]
        gap_idx[role] = gi
        if gi.size:
            gap_list[role] = np.column_stack([t[gi], t[gi + 1]])  # rows (from, to) s
        if t.size > 2:
            dropped[role] = lost
    return dataclasses.replace(roles, series=series), _Layout(t0, gap_idx, gap_list, dropped)


def _aligned(roles: _Roles, layout: _Layout, lo: int = 0, hi: int | None = None) -> dict[str, np.ndarray]:
    """The aligned frame's rows lo..hi (ring-speed samples) as columns: t_s, every role, ring_gap_after."""
    t_all, v_all = roles.series[BASE_ROLE]
    t_base = t_all[lo:hi]
    cols = {"t_s": t_base}  # times are from t0 already (``_layout``)
    for role, (t, v) in roles.series.items():
        if role == BASE_ROLE:
            cols[role] = v_all[lo:hi]
            continue
        # the samples around this slice only (searchsorted on sorted times), then one merge pass
        a = max(int(np.searchsorted(t, t_base[0], "right")) - 1, 0) if t_base.size else 0
        b = min(int(np.searchsorted(t, t_base[-1], "left")) + 1, t.size) if t_base.size else 0
        gi = layout.gap_idx[role]
        gi = gi[(gi >= a) & (gi < b)] - a
        cols[role] = align(t_base, t[a:b], v[a:b], gi)
    after = np.zeros(t_base.size, bool)
    gi = layout.gap_idx[BASE_ROLE]
    stop = t_all.size if hi is None else hi
    after[gi[(gi >= lo) & (gi < stop)] - lo] = True
    cols["ring_gap_after"] = after
    return cols


def open_recording(path: str | Path, *, dbc: str | Path | None = None,
                   channels: str | Path | ChannelMap | None = None, fmt: LogFormat | None = None) -> Recording:
    """Read a rig log of any supported format into a ``Recording`` (see module doc). What reading
    noticed is on ``Recording.notes`` (decoders/notes.py); an error that ends the read carries the
    notes made before it (``notes.attached``). ``fmt``: the log's format as the caller found it
    (``replay.logs.open_log`` finds it once); else it is found here, from the name."""
    path = Path(path)
    with reading() as notes:  # (an error that ends the read carries the notes made before it: they say why)
        roles, layout = _layout(_read_roles(path, fmt, dbc, channels))
    t0 = layout.t0
    return Recording(
        path=str(path), frame=pl.DataFrame(_aligned(roles, layout)),  # polars takes numpy's arrays without a copy
        series={r: pl.DataFrame({"t_s": t, "value": v}) for r, (t, v) in roles.series.items()},
        sources=roles.sources, metadata=roles.metadata, start_epoch_s=t0, gaps=layout.gaps, dropped=layout.dropped,
        inputs=roles.inputs, notes=tuple(m for m, _ in notes), channels=roles.channels)


@dataclass(frozen=True)
class AlignedSlices:
    """The aligned frame of ``open_recording`` as consecutive slices of ``rows`` samples (a long
    log is written without ever holding the whole table), each a polars frame over numpy's
    arrays (not copied)."""

    n_rows: int
    n_columns: int
    duration_s: float
    schema: dict  # column -> polars dtype, as every slice has it
    slices: object  # iterator of pl.DataFrame


def aligned_slices(path: str | Path, *, dbc: str | Path | None = None,
                   channels: str | Path | ChannelMap | None = None, rows: int = 1 << 18,
                   fmt: LogFormat | None = None) -> AlignedSlices:
    """The aligned frame of a CAN log handed out ``rows`` rows at a time (what ``rigreplay
    decode`` sinks to Parquet/CSV), memory bounded by a slice, not the log. ``dbc`` and ``channels``
    and ``fmt`` as for ``open_recording``. Returns ``AlignedSlices`` (schema and an iterator of polars frames)."""
    path = Path(path)
    roles, layout = _layout(_read_roles(path, fmt, dbc, channels))
    t_base = roles.series[BASE_ROLE][0]

    def slices():
        for lo in range(0, t_base.size, rows):
            yield pl.DataFrame(_aligned(roles, layout, lo, min(lo + rows, t_base.size)))

    schema = {"t_s": pl.Float64, **{r: pl.Float64 for r in roles.series}, "ring_gap_after": pl.Boolean}
    return AlignedSlices(t_base.size, len(roles.series) + 1, float(t_base[-1]), schema, slices())
