"""Any rig log -> a ``Recording``: the roles of the channel map as SI series, and one frame
aligned on the ring-speed samples, which is what the models and estimators consume.

Flow: log --(can_frames | mcap_log)--> signals --(channels map, units)--> role series
--(align)--> ``Recording.frame`` with ``t_s`` (seconds from the first sample) and one column
per role. Values are interpolated onto the ring timeline only between samples that are
close together; across a gap in a channel (dropped frames, a pause) they are NaN and the gap
is listed in ``Recording.gaps`` — never silently bridged.
"""
from __future__ import annotations

import json
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import polars as pl

from .can_frames import read_frames
from .can_signals import decode_can, load_dbc
from .channels import PLAUSIBLE, ROLES, ChannelMap, MappingError, Source, load_map, si_factor
from .errors import CorruptLogError, DecodeError, UnsupportedFormatError
from .formats import format_of, is_log, manifest_path  # noqa: F401  (is_log: part of this module's API)
from .mcap_log import read_mcap

BASE_ROLE = "ring_speed_radps"  # the fastest channel: the aligned frame's timeline
GAP_FACTOR = 3.0  # a step longer than this many median sample periods is a gap


class TimestampWarning(UserWarning):
    """Timestamps went backwards or repeated; the series was sorted and duplicates dropped."""


@dataclass(frozen=True)
class Recording:
    path: str
    frame: pl.DataFrame  # t_s + one Float64 column per role, on the base role's samples
    series: dict[str, pl.DataFrame]  # role -> its own samples (t_s, value), SI
    sources: dict[str, str]  # role -> where it came from (for labels and errors)
    metadata: dict[str, str]  # tire, rig, test_id, tire_file, rig_file ... (from manifest / MCAP metadata)
    start_epoch_s: float  # log time of t_s = 0 (Unix seconds when the log is absolute)
    gaps: dict[str, list[tuple[float, float]]] = field(default_factory=dict)  # role -> [(t0, t1)] s
    dropped: dict[str, int] = field(default_factory=dict)  # role -> steps of 1.5..3 periods (a lost sample)
    inputs: tuple[str, ...] = ()  # every file this recording was read from: log, manifest, DBC, channel map

    @property
    def duration_s(self) -> float:
        return float(self.frame["t_s"][-1]) if self.frame.height else 0.0


# ---------------------------------------------------------------- signal sources


@dataclass
class _Signals:
    """What a log offers: named series with units, and how to list them for an error."""

    can: dict[str, pl.DataFrame] = field(default_factory=dict)  # message -> t_s + signals
    can_units: dict[str, dict[str, str]] = field(default_factory=dict)
    mcap: dict[str, pl.DataFrame] = field(default_factory=dict)  # topic -> t_s + fields
    metadata: dict[str, str] = field(default_factory=dict)
    inputs: list[str] = field(default_factory=list)  # the files read besides the log (manifest, DBC)

    def get(self, src: Source) -> tuple[np.ndarray, np.ndarray, str | None] | None:
        if src.signal:
            msg, sig = src.signal.split(".", 1)
            table = self.can.get(msg)
            if table is None or sig not in table.columns:
                return None
            return table["t_s"].to_numpy(), table[sig].to_numpy(), self.can_units[msg].get(sig, "")
        table = self.mcap.get(src.topic)
        if table is None or src.field not in table.columns:
            return None
        return table["t_s"].to_numpy(), table[src.field].cast(pl.Float64).to_numpy(), None

    def available(self) -> list[str]:
        out = [f"{m}.{s}" for m, t in self.can.items() for s in t.columns if s != "t_s"]
        out += [f"{tp} {f}" for tp, t in self.mcap.items() for f in t.columns if f != "t_s"]
        return out


def read_manifest(path: Path) -> dict[str, str]:
    """The log's ``<log>.manifest.json`` (tire, rig, test id, tire/rig file, DBC), {} when absent."""
    side = manifest_path(path)
    if not side.exists():
        return {}
    try:
        return {k: str(v) for k, v in json.loads(side.read_text()).items()}
    except (json.JSONDecodeError, UnicodeDecodeError, AttributeError) as exc:
        raise DecodeError(str(side), f"manifest is not a JSON object: {exc}") from None


def _find_dbc(path: Path, dbc: str | Path | None, meta: dict) -> Path:
    if dbc is not None:
        return Path(dbc)
    if meta.get("dbc"):
        return path.parent / meta["dbc"]
    beside = sorted(path.parent.glob("*.dbc"))
    if len(beside) == 1:
        return beside[0]
    raise DecodeError(str(path), "a CAN log needs a DBC: pass --dbc FILE (or put one .dbc beside the log, "
                                 "or name it in <log>.manifest.json)")


def _from_can(path: Path, dbc, _map: ChannelMap) -> _Signals:
    meta = read_manifest(path)
    db = load_dbc(_find_dbc(path, dbc, meta))
    frames = read_frames(path)
    dec = decode_can(frames, db, source=str(path))
    side = manifest_path(path)
    return _Signals(can=dec.messages, can_units=dec.units, metadata=meta,
                    inputs=[str(side)] * side.exists() + [str(_find_dbc(path, dbc, meta))])


def _from_mcap(path: Path, dbc, cmap: ChannelMap) -> _Signals:
    topics = sorted({s.topic for cands in cmap.roles.values() for s in cands if s.topic})
    # only the mapped topics are decoded, and any topic of raw CAN frames (the DBC's signals)
    log = read_mcap(path, topics=topics or None, with_can=True)
    meta = {k: v for rec in log.metadata.values() for k, v in rec.items()}
    out = _Signals(mcap=dict(log.topics), metadata=meta)
    if log.can_frames is not None and log.can_frames.height:
        dbc_path = _find_dbc(path, dbc, meta)
        dec = decode_can(log.can_frames, load_dbc(dbc_path), source=str(path))
        out.can, out.can_units, out.inputs = dec.messages, dec.units, [str(dbc_path)]
    return out


# format family (formats.py) -> reader of the signals a log of that family offers
SIGNAL_READERS = {"can": _from_can, "mcap": _from_mcap}


def _reader_for(path: Path):
    return SIGNAL_READERS[format_of(path).family]


def raw_frames(path: str | Path):
    """The raw CAN frames of a log (layer 1), None when it has none (an MCAP of decoded messages)."""
    path = Path(path)
    if format_of(path).family == "mcap":
        return read_mcap(path).can_frames
    return read_frames(path)


# ---------------------------------------------------------------- alignment


def _clean(t: np.ndarray, v: np.ndarray, role: str, path: Path) -> tuple[np.ndarray, np.ndarray]:
    back = int(np.sum(np.diff(t) < 0))
    order = np.argsort(t, kind="stable")
    t, v = t[order], v[order]
    dup = np.concatenate([[False], np.diff(t) == 0])
    if back or dup.any():
        warnings.warn(f"{path}: {role}: {back} timestamps went backwards, {int(dup.sum())} repeated; "
                      f"sorted and kept the first of each repeat", TimestampWarning, stacklevel=3)
    keep = ~dup & np.isfinite(t) & ~np.isnan(v)  # NaN = absent (e.g. another multiplexer value)
    lo, hi = PLAUSIBLE.get(role, (-np.inf, np.inf))
    odd = keep & ~((v >= lo) & (v <= hi))  # inf, 1e300, a saturated or garbage signal
    if odd.any():
        warnings.warn(f"{path}: {role}: {int(odd.sum())} of {int(keep.sum())} values outside the plausible "
                      f"{lo:g}..{hi:g} (e.g. {v[odd][0]:g}) left empty", UserWarning, stacklevel=3)
        keep &= ~odd
    return t[keep], v[keep]


def _gaps(t: np.ndarray) -> tuple[np.ndarray, float]:
    """Indices i where t[i] -> t[i+1] is a gap, and the median sample period."""
    if t.size < 3:
        return np.zeros(0, np.int64), np.inf
    dt = np.diff(t)
    period = float(np.median(dt))
    return np.flatnonzero(dt > GAP_FACTOR * period), period


def _align(t_base: np.ndarray, t: np.ndarray, v: np.ndarray, gap_idx: np.ndarray) -> np.ndarray:
    """v at t_base: linear between neighbouring samples, NaN across the gaps (after samples
    ``gap_idx``, from ``_gaps``) and outside the range."""
    out = np.interp(t_base, t, v, left=np.nan, right=np.nan)
    if gap_idx.size:
        k = np.searchsorted(t, t_base, side="right") - 1  # sample at or before
        inside = np.isin(k, gap_idx) & (t_base > t[np.clip(k, 0, t.size - 1)])
        out[inside] = np.nan
    return out


def open_recording(path: str | Path, *, dbc: str | Path | None = None,
                   channels: str | Path | ChannelMap | None = None) -> Recording:
    """Read a rig log of any supported format into a ``Recording`` (see module doc)."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(2, "No such file or directory", str(path))
    if path.is_dir():
        raise UnsupportedFormatError(str(path), "is a folder, not a log (batch reads folders)")
    reader = _reader_for(path)
    cmap = channels if isinstance(channels, ChannelMap) else load_map(channels)
    sig = reader(path, dbc, cmap)
    series: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    sources: dict[str, str] = {}
    for role, cands in cmap.roles.items():
        for src in cands:
            got = sig.get(src)
            if got is None:
                continue
            t, v, dbc_unit = got
            unit = src.unit if src.unit is not None else dbc_unit
            factor = si_factor(unit or "", role, f"{cmap.source}: {src.describe()}")
            t, v = _clean(t, v * (factor * src.sign), role, path)
            if t.size == 0:
                continue  # the signal exists but holds no value: try the next candidate
            series[role] = (t, v)
            sources[role] = f"{src.describe()} [{unit}]" if unit else src.describe()
            break
    missing = sorted((r for r in cmap.required if r not in series), key=lambda r: r not in cmap.own_roles)
    for role in cmap.own_roles - set(series) - set(cmap.required) - {r for r, c in cmap.roles.items() if not c}:
        warnings.warn(f"{path}: {role} is mapped in {cmap.source} but the log has none of: "
                      + "; ".join(s.describe() for s in cmap.roles[role]), UserWarning, stacklevel=2)
    if missing:
        role = missing[0]
        tried = "; ".join(s.describe() for s in cmap.roles.get(role, ())) or "nothing (the map has no entry)"
        avail = sig.available()
        if not avail:
            raise MappingError(str(path), f"the analysis needs {role} ({ROLES[role][2]}) but no signal of the log "
                                          "could be decoded (no frame matches the DBC, or the log holds none)")
        raise MappingError(str(path), f"the analysis needs {role} ({ROLES[role][2]}) but the log has none of: "
                                      f"{tried}. Map it in a channels file (--channels) to one of: "
                                      f"{', '.join(avail[:40])}{' ...' if len(avail) > 40 else ''}")
    if series[BASE_ROLE][0].size < 3:
        raise CorruptLogError(str(path), f"only {series[BASE_ROLE][0].size} {BASE_ROLE} samples: too few to analyse")
    t0 = min(float(t[0]) for t, _ in series.values() if t.size)
    t_base = series[BASE_ROLE][0]
    cols = {"t_s": t_base - t0}
    gaps: dict[str, list[tuple[float, float]]] = {}
    dropped: dict[str, int] = {}
    for role, (t, v) in series.items():
        gi, period = _gaps(t)
        cols[role] = v if role == BASE_ROLE else _align(t_base, t, v, gi)
        if gi.size:
            gaps[role] = [(float(t[i] - t0), float(t[i + 1] - t0)) for i in gi]
        if t.size > 2:
            dt = np.diff(t)
            dropped[role] = int(np.sum((dt > 1.5 * period) & (dt <= GAP_FACTOR * period)))
        if role == BASE_ROLE:
            base_gaps = gi
    cols["ring_gap_after"] = np.isin(np.arange(t_base.size), base_gaps)
    frame = pl.DataFrame(cols)
    return Recording(
        path=str(path), frame=frame,
        series={r: pl.DataFrame({"t_s": t - t0, "value": v}) for r, (t, v) in series.items()},
        sources=sources, metadata=sig.metadata, start_epoch_s=t0, gaps=gaps, dropped=dropped,
        inputs=tuple(dict.fromkeys([str(path), *sig.inputs] + ([str(cmap.source)] if channels is not None else []))))
