"""The decoded columns of the bus so far, as a ``Recording`` of a window of them: frames are decoded
a batch at a time by the decoders' own ``SignalDecoder`` (with the DBC and only the signals the
channel map names), kept per message in growing arrays, and the part before the window let go
(``trim``) — before a lock the last ``history_s``, during an event everything from before its
brake — so memory stays flat however long the session runs.

``recording()`` turns the window into the Recording ``open_recording`` would make of the same
frames (the same role mapping, units, cleaning, gaps and alignment: ``decoders.recording``), with
times from the session's first sample, so an event's analysis on it is the analysis of the
recorded file."""
from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import polars as pl

from ...decoders.can_signals import SignalDecoder
from ...decoders.channels import ChannelMap, MappingError
from ...decoders.dbc import signal_range
from ...decoders.errors import CorruptLogError
from ...decoders.notes import collecting
from ...decoders.recording import Recording, _aligned, _layout, _Signals, _wanted
from .roles import RoleMapping


@dataclass(frozen=True)
class Samples:
    """The newest samples of each role (what a tick shows): role -> (t_s from t0, value SI), gaps."""
    series: Mapping[str, tuple[np.ndarray, np.ndarray]]
    gaps: dict[str, np.ndarray]


class LazySeries(Mapping):
    """A window Recording's ``series`` (role -> polars frame of ``t_s``, ``value``), each frame made
    when first asked for: the session makes its Recording 5-10 times a second, and most of its
    series are never read as frames (the event search reads the brake's, the sender the arrays,
    ``arrays``: role -> (t_s, value) numpy, times from t0)."""

    def __init__(self, arrays: dict[str, tuple[np.ndarray, np.ndarray]]):
        self.arrays, self._frames = arrays, {}

    def __getitem__(self, role: str) -> pl.DataFrame:
        got = self._frames.get(role)
        if got is None:
            t, v = self.arrays[role]
            got = self._frames[role] = pl.DataFrame({"t_s": t, "value": v})
        return got

    def __iter__(self):
        return iter(self.arrays)

    def __len__(self) -> int:
        return len(self.arrays)

    def __reduce__(self):  # to a worker: the arrays only
        return LazySeries, (self.arrays,)


class Columns:
    """One message's columns (``t_s`` + signals) so far: appended at the end, let go at the start."""

    def __init__(self):
        self.cols: dict[str, np.ndarray] = {}
        self.lo = self.hi = 0

    def append(self, cols: dict[str, np.ndarray]) -> None:
        """Appends a batch of columns (``t_s`` and signals) at the end, moving or growing the arrays as needed."""
        m = cols["t_s"].size
        if not self.cols:
            self.cols = {k: np.empty(max(4096, 2 * m), v.dtype) for k, v in cols.items()}
        cap = self.cols["t_s"].size
        if self.hi + m > cap:  # move the live part to the front, and grow when it is more than half
            n = self.hi - self.lo
            size = cap if 2 * (n + m) <= cap else 2 * (n + m)
            self.cols = {k: _moved(v, self.lo, self.hi, size) for k, v in self.cols.items()}
            self.lo, self.hi = 0, n
        for k, v in cols.items():
            self.cols[k][self.hi:self.hi + m] = v
        self.hi += m

    def trim(self, t_from: float) -> None:
        """Let go of the rows before log time ``t_from`` (the bus's own seconds)."""
        if self.cols:
            self.lo += int(np.searchsorted(self.cols["t_s"][self.lo:self.hi], t_from))

    def copy(self, t_from: float | None = None) -> dict[str, np.ndarray]:
        """A copy of the columns kept, from ``t_from`` (s) on when given."""
        lo = self.lo
        if t_from is not None:
            lo += int(np.searchsorted(self.cols["t_s"][self.lo:self.hi], t_from))
        return {k: v[lo:self.hi].copy() for k, v in self.cols.items()}

    @property
    def rows(self) -> int:
        """The number of rows kept."""
        return self.hi - self.lo


def _moved(v: np.ndarray, lo: int, hi: int, size: int) -> np.ndarray:
    out = np.empty(size, v.dtype) if size != v.size else v
    out[:hi - lo] = v[lo:hi]
    return out


class Window:
    """What the session has decoded and keeps (see the module doc)."""

    def __init__(self, db, cmap: ChannelMap, *, source: str, inputs: tuple[str, ...] = (),
                 metadata: dict | None = None):
        self.db, self.cmap, self.source = db, cmap, source
        self.decoder = SignalDecoder(db, source=source, wanted=_wanted(cmap))
        # the ids the DBC decodes (None: it has J1939 messages, matched by their group number): the
        # session turns only these frames into arrays (a rig's bus carries much else)
        self.ids: frozenset[int] | None = None if self.decoder.j1939 else frozenset(
            m.frame_id for m in self.decoder.messages)
        self.messages: dict[str, Columns] = {}
        self.inputs, self.metadata = list(inputs), dict(metadata or {})
        self.t0: float | None = None  # the bus time of the session's first mapped sample: t_s = 0
        self.notes: list[str] = []  # what decoding noticed, each once
        self.frames = 0
        self.t_last: float | None = None  # bus time of the latest frame
        self._described_for, self._units, self._ranges = -1, {}, {}
        self.mapping = RoleMapping(Path(source), cmap)

    def add(self, raw, *, frames: int | None = None, t_last: float | None = None) -> None:
        """One batch of ``RawFrames``; ``frames``, ``t_last``: the batch's count and latest time when
        ``raw`` holds only its frames of the DBC's ids (``ids``)."""
        frames = raw.t_s.size if frames is None else frames
        if t_last is None and raw.t_s.size:
            t_last = float(raw.t_s.max())
        if not frames or t_last is None:
            return
        self.frames += frames
        self.t_last = t_last if self.t_last is None else max(self.t_last, t_last)
        if not raw.t_s.size:
            return
        self.decoder.add(raw)
        for name, cols in self.decoder.columns().items():
            self.messages.setdefault(name, Columns()).append(cols)

    def trim(self, t_from_s: float) -> None:
        """Let go of everything before ``t_from_s`` (seconds from t0)."""
        if self.t0 is not None:
            for c in self.messages.values():
                c.trim(self.t0 + t_from_s)

    def recording(self, *, last_s: float | None = None) -> Recording | None:
        """The window as a Recording (times from t0); None while a role the analysis needs has no
        sample yet (the slow messages have not come round). ``last_s``: only its last seconds
        (what that part lacks is not noted)."""
        got = self._roles(last_s)
        if got is None:
            return None
        roles, layout, t0 = got
        return _window_recording(self.source, roles, layout, t0, tuple(self.notes))

    def samples(self, *, last_s: float) -> Samples | None:
        """Each role's samples of the last ``last_s`` (times from t0, SI, cleaned as the Recording's)
        and their gaps: what the viewer gets each tick, without the aligned frame (None: not yet)."""
        got = self._roles(last_s) if self.t0 is not None else None
        if got is None:
            return None
        roles, layout, _ = got
        off = layout.t0  # _layout counts from the part's first sample: back on the session's clock
        series, done = {}, {}
        for role, (t, v) in roles.series.items():
            if id(t) not in done:
                done[id(t)] = t + off
            series[role] = (done[id(t)], v)
        return Samples(series, {r: g + off for r, g in layout.gaps.items()})

    def _described(self) -> tuple[dict, dict]:
        """The units and DBC ranges of the messages seen so far (made again only when one more appears)."""
        present = self.decoder.present
        if self._described_for != len(present):  # (messages are only ever added to it)
            seen = [m for m in self.decoder.messages if m.name in present]
            self._units = {m.name: {s.name: s.unit or "" for s in m.signals} for m in seen}
            self._ranges = {m.name: {s.name: signal_range(s) for s in m.signals} for m in seen}
            self._described_for = len(present)
        return self._units, self._ranges

    def _roles(self, last_s: float | None):
        units, ranges = self._described()
        t_from = None if last_s is None or self.t_last is None else self.t_last - last_s
        can = {name: c.copy(t_from) for name, c in self.messages.items() if c.rows}
        can = {name: c for name, c in can.items() if c["t_s"].size}
        if self.t0 is None:
            firsts = [float(c["t_s"][0]) for c in can.values()]
            if not firsts:
                return None
            t0 = min(firsts)
        else:
            t0 = self.t0
        for c in can.values():
            c["t_s"] -= t0
        sig = _Signals(can=can, can_units=units, can_ranges=ranges, metadata=dict(self.metadata),
                       inputs=list(self.inputs))
        with collecting() as notes:
            try:
                roles, layout = _layout(self.mapping.roles(sig, tuple(can)))
            except (MappingError, CorruptLogError):
                if self.t0 is None or last_s is not None:
                    return None  # not every message has come round yet
                raise
        if last_s is None:
            self._note(m for m, _ in notes)
        if self.t0 is None:
            self.t0 = t0
        return roles, layout, t0

    def _note(self, messages) -> None:
        for m in messages:
            if m not in self.notes:
                self.notes.append(m)


def _window_recording(source: str, roles, layout, t0: float, notes: tuple[str, ...]) -> Recording:
    """``open_recording``'s Recording of the window, its times put back on the session's clock
    (``_layout`` counts them from the window's first sample)."""
    off = layout.t0
    done: set[int] = set()
    for t, _ in roles.series.values():
        if id(t) not in done:
            done.add(id(t))
            t += off
    gaps = {r: g + off for r, g in layout.gaps.items()}
    layout = dataclasses.replace(layout, t0=0.0, gaps=gaps)
    return Recording(
        path=source, frame=pl.DataFrame(_aligned(roles, layout)),
        series=LazySeries({r: (t, v) for r, (t, v) in roles.series.items()}),
        sources=roles.sources, metadata=roles.metadata, start_epoch_s=t0, gaps=gaps, dropped=layout.dropped,
        inputs=roles.inputs, notes=notes, channels=roles.channels)
