"""What a rig log holds, before any channel map: the inventory ``rigreplay inspect`` prints.

For a CAN log (every format python-can reads; raw CAN frames in MCAP too) every CAN id seen with
its DBC message (or none), and every signal of every message present: what the DBC says (unit,
scale, offset, range, comment) beside what the data show (samples, rate, first/last time, min/max
in the DBC's unit, the share of samples at the range's limits and when, gaps). For an MCAP file
every topic and numeric field. Times are seconds from the log's first frame (message). The log
streams through (``iter_frames`` batches decoded by ``SignalDecoder`` with every signal wanted,
the next batch prepared in a thread): per signal only running statistics and a decimated copy
(``Trace``, at most ``trace_samples`` buckets, what ``propose.py`` reads) are kept.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .can_signals import SignalDecoder, load_dbc, pgn_of
from .dbc import range_given, signal_range
from .errors import UnsupportedFormatError
from .formats import LogFormat, format_of
from .notes import note, reading

TRACE_SAMPLES = 20_000  # buckets of a signal's decimated copy, at most
SATURATION_STEPS = 0.5  # a sample within this many scale steps of a range limit is at the limit
GAP_PERIODS = 3.0  # a step longer than this many median periods is a gap


@dataclass(frozen=True)
class Trace:
    """A signal in buckets of ``per_bucket`` samples: mean time [s from the log's start], mean, min, max."""
    t_s: np.ndarray
    mean: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    per_bucket: int


@dataclass(frozen=True)
class Saturation:
    """Samples at one limit of the DBC's range: their share of all samples and when."""
    share: float
    t_first_s: float | None
    t_last_s: float | None


@dataclass(frozen=True)
class SeriesStats:
    """What the data of one signal (or MCAP field) show; values in the signal's own unit."""
    n_samples: int
    rate_hz: float
    t_first_s: float | None
    t_last_s: float | None
    value_min: float | None
    value_max: float | None
    period_median_s: float | None
    n_gaps: int  # steps longer than GAP_PERIODS median periods
    gap_longest_s: float
    at_min: Saturation | None = None  # None: no range to reach (MCAP fields, float signals)
    at_max: Saturation | None = None


@dataclass(frozen=True)
class DbcSignal:
    """What the DBC says of a signal. ``minimum``/``maximum``: the DBC's, or (``range_from`` "bits")
    what the bit length, signedness, scale and offset allow."""
    unit: str
    scale: float
    offset: float
    minimum: float
    maximum: float
    range_from: str  # "dbc" or "bits"
    comment: str
    is_float: bool
    is_multiplexer: bool
    n_choices: int  # named values (VAL_) the DBC gives


@dataclass(frozen=True)
class SignalInfo:
    """One signal of a CAN message (``owner`` the message) or one numeric field of an MCAP topic."""
    owner: str
    name: str
    stats: SeriesStats
    dbc: DbcSignal | None = None
    trace: Trace | None = field(default=None, repr=False, compare=False, metadata={"json": False})

    @property
    def key(self) -> str:
        """``Message.Signal`` (a DBC's) or ``topic field`` (an MCAP's)."""
        return f"{self.owner}.{self.name}" if self.dbc is not None else f"{self.owner} {self.name}"


@dataclass(frozen=True)
class CanIdInfo:
    """One CAN id of the log: its frames, rate, DLCs and, with a DBC, its message and signals."""
    arbitration_id: int
    is_extended: bool
    n_frames: int
    rate_hz: float
    t_first_s: float
    t_last_s: float
    message: str | None  # None: not in the DBC
    comment: str = ""
    signals: tuple[SignalInfo, ...] = ()  # the message's (listed under the first id that carries it)


@dataclass(frozen=True)
class TopicInfo:
    """One MCAP topic: its schema, message count, rate and fields."""
    topic: str
    schema: str
    n_messages: int
    rate_hz: float
    t_first_s: float
    t_last_s: float
    fields: tuple[SignalInfo, ...] = ()


@dataclass(frozen=True)
class Inventory:
    """What one log holds, as ``rigreplay inspect`` prints it: CAN ids (with signals) or MCAP topics."""
    path: str
    family: str  # "can" or "mcap"
    dbc: str | None
    start_epoch_s: float  # log time of t = 0 (Unix seconds when the log is absolute)
    duration_s: float
    n_frames: int  # CAN data and remote frames
    n_error_frames: int
    can_ids: tuple[CanIdInfo, ...] = ()
    topics: tuple[TopicInfo, ...] = ()
    notes: tuple[str, ...] = ()

    def signals(self) -> list[SignalInfo]:
        """Every CAN signal and MCAP field, in the order listed."""
        return [s for i in self.can_ids for s in i.signals] + [f for tp in self.topics for f in tp.fields]


def _rate(n: int, t_first: float | None, t_last: float | None) -> float:
    return (n - 1) / (t_last - t_first) if n > 1 and t_last > t_first else 0.0


# ---------------------------------------------------------------- running statistics


class _Decimator:
    """Buckets of ``k`` consecutive samples (sums of time and value, min, max, count); when the
    buckets would exceed ``cap``, neighbours merge and ``k`` doubles."""

    def __init__(self, cap: int):
        self.cap, self.k, self.n = cap, 1, 0
        self.cols = np.zeros((5, min(cap + 1, 1024)))  # t sum, value sum, min, max, count (one spare column)
        self.pending = (np.zeros(0), np.zeros(0))

    def _merge(self) -> None:
        c, n = self.cols[:, :self.n], self.n
        a, b = c[:, 0:n - 1:2], c[:, 1:n:2]
        m = a.shape[1]
        c[:, :m] = np.stack([a[0] + b[0], a[1] + b[1], np.minimum(a[2], b[2]), np.maximum(a[3], b[3]), a[4] + b[4]])
        if n % 2:
            c[:, m] = c[:, n - 1]
        self.n, self.k = m + n % 2, self.k * 2

    def add(self, t: np.ndarray, v: np.ndarray) -> None:
        if self.pending[0].size:
            t, v = np.concatenate([self.pending[0], t]), np.concatenate([self.pending[1], v])
        while self.n + t.size // self.k > self.cap:
            self._merge()
        m = t.size // self.k
        if self.n + m > self.cols.shape[1]:
            grown = np.zeros((5, min(self.cap + 1, max(2 * self.cols.shape[1], self.n + m))))
            grown[:, :self.n] = self.cols[:, :self.n]
            self.cols = grown
        tb, vb = t[:m * self.k].reshape(m, self.k), v[:m * self.k].reshape(m, self.k)
        self.cols[:, self.n:self.n + m] = [tb.sum(1), vb.sum(1), vb.min(1), vb.max(1), np.full(m, self.k)]
        self.n += m
        self.pending = (t[m * self.k:].copy(), v[m * self.k:].copy())

    def trace(self) -> Trace:
        t, v = self.pending
        if t.size:
            if self.n == self.cap:
                self._merge()
            self.cols[:, self.n] = [t.sum(), v.sum(), v.min(), v.max(), t.size]
            self.n += 1
        c = self.cols[:, :self.n]
        return Trace(c[0] / c[4], c[1] / c[4], c[2].copy(), c[3].copy(), self.k)


class _Running:
    """One signal's statistics, a batch at a time (times already from the log's start)."""

    def __init__(self, limits: tuple[float, float, float] | None, keep: tuple[int, tuple[float, float] | None]):
        self.limits, self.window = limits, keep[1]  # (lowest, highest, step) the signal can say; the times kept
        self.n, self.vmin, self.vmax = 0, math.inf, -math.inf
        self.t_first = self.t_last = None
        self.sat = [[0, None, None], [0, None, None]]  # at min, at max: [count, first, last]
        self.medians: list[tuple[float, int]] = []  # (median step, steps) of each batch
        self.long_steps: list[np.ndarray] = []  # steps over twice their batch's median: gap candidates
        self.decimated = _Decimator(keep[0])

    def add(self, t: np.ndarray, v: np.ndarray) -> None:
        ok = np.isfinite(v) if self.window is None else np.isfinite(v) & (t >= self.window[0]) & (t <= self.window[1])
        t, v = (t, v) if ok.all() else (t[ok], v[ok])
        if v.size == 0:
            return
        steps = np.diff(t if self.t_last is None else np.concatenate([[self.t_last], t]))
        if steps.size:
            med = float(np.median(steps))
            self.medians.append((med, steps.size))
            self.long_steps.append(steps[steps > 2 * med])
        self.n += v.size
        self.vmin, self.vmax = min(self.vmin, float(v.min())), max(self.vmax, float(v.max()))
        self.t_first, self.t_last = float(t[0]) if self.t_first is None else self.t_first, float(t[-1])
        if self.limits is not None:
            lo, hi, step = self.limits
            for s, at in zip(self.sat, (v <= lo + SATURATION_STEPS * step, v >= hi - SATURATION_STEPS * step),
                             strict=True):
                hit = np.flatnonzero(at)
                if hit.size:
                    s[0] += hit.size
                    s[1] = float(t[hit[0]]) if s[1] is None else s[1]
                    s[2] = float(t[hit[-1]])
        self.decimated.add(t, v)

    def stats(self) -> SeriesStats:
        med = None
        if self.medians:  # the batches' medians, weighted by their steps
            m = sorted(self.medians)
            cum = np.cumsum([w for _, w in m])
            med = m[int(np.searchsorted(cum, cum[-1] / 2))][0]
        long = np.concatenate(self.long_steps) if self.long_steps else np.zeros(0)
        gaps = long[long > GAP_PERIODS * med] if med else long[:0]
        sat = [None, None] if self.limits is None else [
            Saturation(c / self.n if self.n else 0.0, a, b) for c, a, b in self.sat]
        found = self.n > 0
        return SeriesStats(self.n, _rate(self.n, self.t_first, self.t_last), self.t_first, self.t_last,
                           self.vmin if found else None, self.vmax if found else None, med, int(gaps.size),
                           float(gaps.max()) if gaps.size else 0.0, *sat)


class _Ids:
    """Frames per (arbitration id, extended), with the first and last time (in log order)."""

    def __init__(self):
        self.seen: dict[tuple[int, bool], list] = {}
        self.keys, self.n_frames, self.n_error = np.array([-1]), 0, 0  # id | extended << 32, sorted (-1: none)

    def add(self, raw, t0: float) -> None:
        data = ~raw.is_error_frame
        self.n_error += int(raw.is_error_frame.sum())
        key = raw.arbitration_id[data].astype(np.int64) | (raw.is_extended_id[data].astype(np.int64) << 32)
        pos = np.searchsorted(self.keys, key)  # the ids seen so far: a lookup, no sort (a new id: once)
        if not np.array_equal(self.keys[np.minimum(pos, self.keys.size - 1)], key):
            self.keys = np.union1d(self.keys, key)
            pos = np.searchsorted(self.keys, key)
        self.n_frames, t = self.n_frames + key.size, raw.t_s[data] - t0
        for k, c in enumerate(np.bincount(pos, minlength=self.keys.size).tolist()):
            if c:
                hit = pos == k
                a, b, ident = float(t[hit.argmax()]), float(t[hit.size - 1 - hit[::-1].argmax()]), int(self.keys[k])
                s = self.seen.setdefault((ident & 0xFFFFFFFF, bool(ident >> 32)), [0, a, b])
                s[0], s[1], s[2] = s[0] + c, min(s[1], a), max(s[2], b)


def dbc_signal(s) -> DbcSignal:
    """A cantools signal as the inventory lists it; the range from the bits where the DBC gives
    none (or gives [0|0], which DBC editors write for 'no range')."""
    scale, offset = float(s.scale or 1.0), float(s.offset or 0.0)
    lo, hi, _ = signal_range(s)
    given = range_given(s)
    return DbcSignal(s.unit or "", scale, offset, lo, hi, "dbc" if given else "bits", str(s.comment or ""),
                     bool(s.is_float), bool(s.is_multiplexer), len(s.choices or {}))


def _load(path: Path, dbc, meta: dict):
    """(path, database) of the DBC for ``path``: the one given, the manifest's (metadata's), the one beside the
    log; (None, None) when there is none."""
    beside = sorted(path.parent.glob("*.dbc"))
    from .safe_io import named_beside

    found = Path(dbc) if dbc is not None else named_beside(path, meta, "dbc", flag="--dbc") if meta.get("dbc") else \
        beside[0] if len(beside) == 1 else None
    if found is None:
        note(f"{path}: no DBC (pass --dbc FILE): the CAN ids are listed, their signals are not decoded", UserWarning)
        return None, None
    return found, load_dbc(found)


def _can_side(batches, db, source: str, keep: tuple, t0: float | None = None):
    """(ids, message -> signal -> running statistics, t0, t_end) of CAN frame batches, streamed."""
    from .prefetch import prefetch

    dec = SignalDecoder(db, source=source, wanted=None) if db is not None else None
    ids, running, t_end = _Ids(), {}, 0.0
    ranges = {m.name: {s.name: dbc_signal(s) for s in m.signals} for m in db.messages} if db is not None else {}
    for raw, prepared in prefetch((raw, dec.prepare(raw) if dec else None) for raw in batches):
        if raw.t_s.size == 0:
            continue
        t0 = float(raw.t_s.min()) if t0 is None else t0
        t_end = max(t_end, float(raw.t_s.max()) - t0)
        ids.add(raw, t0)
        if dec is None:
            continue
        dec.add_prepared(prepared)
        for msg, cols in dec.columns().items():  # this batch's columns only: the decoder keeps nothing
            t = cols.pop("t_s") - t0
            for sig, v in cols.items():
                d = ranges[msg][sig]
                limits = None if d.is_float else (d.minimum, d.maximum, abs(d.scale))
                running.setdefault(msg, {}).setdefault(sig, _Running(limits, keep)).add(t, v)
    if dec is not None:
        dec.result()  # its notes: ids not in the DBC, frames too short
    return ids, running, ranges, (0.0 if t0 is None else t0), t_end


def _can_ids(ids: _Ids, running: dict, ranges: dict, db) -> tuple[CanIdInfo, ...]:
    """Each id with its message (matched as ``SignalDecoder`` does: id and extended flag, J1939 by PGN)."""
    plain = {(m.frame_id, bool(m.is_extended_frame)): m for m in reversed(db.messages if db is not None else ())
             if getattr(m, "protocol", None) != "j1939"}
    j1939 = {int(pgn_of(np.array([m.frame_id]))[0]): m for m in (db.messages if db is not None else ())
             if getattr(m, "protocol", None) == "j1939"}
    out, listed, empty = [], set(), _Running(None, (1, None))  # empty: a signal no frame carried
    for (fid, ext), (n, a, b) in sorted(ids.seen.items()):
        m = plain.get((fid, ext)) or (j1939.get(int(pgn_of(np.array([fid]))[0])) if ext else None)
        sigs = ()
        if m is not None and m.name not in listed:
            listed.add(m.name)
            got = running.get(m.name, {})
            sigs = tuple(SignalInfo(m.name, s.name, got.get(s.name, empty).stats(), ranges[m.name][s.name],
                                    got[s.name].decimated.trace() if s.name in got else None) for s in m.signals)
        out.append(CanIdInfo(fid, ext, n, _rate(n, a, b), a, b, None if m is None else m.name,
                             str(getattr(m, "comment", "") or ""), sigs))
    return tuple(out)


def _from_can(path: Path, fmt: LogFormat, dbc, keep: tuple) -> Inventory:
    from .can_frames import iter_frames
    from .recording import read_manifest

    dbc_path, db = _load(path, dbc, read_manifest(path))
    ids, running, ranges, t0, t_end = _can_side(iter_frames(path, fmt=fmt), db, str(path), keep)
    return Inventory(str(path), "can", None if dbc_path is None else str(dbc_path), t0, t_end, ids.n_frames,
                     ids.n_error, _can_ids(ids, running, ranges, db))


def _topic(topic: str, frame, schema: str, t0: float, keep: tuple) -> TopicInfo:
    import polars as pl

    t = frame["t_s"].to_numpy() - t0
    fields = []
    for name in frame.columns:
        if name != "t_s" and frame[name].dtype.is_numeric():
            run = _Running(None, keep)
            run.add(t, frame[name].cast(pl.Float64).fill_null(np.nan).to_numpy())
            fields.append(SignalInfo(topic, name, run.stats(), None, run.decimated.trace()))
    return TopicInfo(topic, schema, frame.height, _rate(frame.height, t[0], t[-1]), float(t[0]), float(t[-1]),
                     tuple(fields))


def _from_mcap(path: Path, fmt: LogFormat, dbc, keep: tuple) -> Inventory:
    from .can_frames import raw_from_frame
    from .mcap_log import read_mcap

    log = read_mcap(path, with_can=True)
    frames = {tp: f for tp, f in log.topics.items() if f.height}
    can = log.can_frames if log.can_frames is not None and log.can_frames.height else None
    t0 = min([float(f["t_s"].min()) for f in frames.values()] + ([float(can["t_s"].min())] if can is not None else []),
             default=0.0)
    topics = tuple(_topic(tp, f, log.schema_of.get(tp, ""), t0, keep) for tp, f in frames.items())
    ids, dbc_path, db, t_end = _Ids(), None, None, max((tp.t_last_s for tp in topics), default=0.0)
    running = ranges = {}
    if can is not None:
        dbc_path, db = _load(path, dbc, {k: v for rec in log.metadata.values() for k, v in rec.items()})
        ids, running, ranges, _, end = _can_side([raw_from_frame(can)], db, str(path), keep, t0)
        t_end = max(t_end, end)
    return Inventory(str(path), "mcap", None if dbc_path is None else str(dbc_path), t0, t_end, ids.n_frames,
                     ids.n_error, _can_ids(ids, running, ranges, db) if can is not None else (), topics)


def inventory(path: str | Path, *, dbc: str | Path | None = None, trace_samples: int = TRACE_SAMPLES,
              window_s: tuple[float, float] | None = None, fmt: LogFormat | None = None) -> Inventory:
    """The inventory of a log (see the module doc); what reading noticed is on ``Inventory.notes`` (an
    error that ends the read carries them, as ``open_recording``'s does). ``window_s``: the signals' samples only from .. to
    (s from the log's start), e.g. a test's full-rate detail in a long log; the CAN ids count every frame.
    ``fmt``: the log's format where the caller found it (``replay.logs.open_log``); else from its name."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(2, "No such file or directory", str(path))
    if path.is_dir():
        raise UnsupportedFormatError(str(path), "is a folder, not a log")
    fmt = fmt or format_of(path)
    reader = fmt.record.function("inventory")  # the family's (formats.FAMILIES)
    with reading() as notes:  # (an error that ends the read carries the notes made before it)
        inv = reader(path, fmt, dbc, (trace_samples, window_s))
    return dataclasses.replace(inv, notes=tuple(m for m, _ in notes))
