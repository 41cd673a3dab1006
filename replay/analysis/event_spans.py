"""Where a long CAN log's braking events can be (pass 1 of reading it in spans: replay/logs.py):
one cheap pass over the drum, the brake and a reduced hub, no aligned frame.

A lock (events.py) needs the drum turning and, with a brake channel, the brake on; without one,
the hub still. So a candidate is a brake sample above its threshold while the drum turns faster
than ``moving_drum_mps`` (each brake role), or, without a brake channel, a ``BIN_S`` bin of the
hub whose smallest |speed| is under twice ``lock_speed_radps`` while the drum turns. A span runs
from the last brake sample at or below the threshold before the candidates (without a brake: the
last bin in which the hub turned freely, above twice ``lock_speed_radps``) to the drum's first
sample below ``stop_speed_mps`` after them, widened by ``before_s`` / ``after_s``; spans closer
than ``MERGE_S`` are one. Everything ``find_events`` looks at for an event lies inside its span.
"""
from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from ...decoders.can_frames import iter_frames
from ...decoders.can_signals import SignalDecoder, load_dbc
from ...decoders.channels import ChannelMap, load_map, si_factor
from ...decoders.notes import collecting
from ...decoders.recording import _find_dbc, read_manifest
from .events import _BRAKE_ON, EventOptions

BIN_S = 0.05  # the hub is kept as (bin, smallest |speed|, largest |speed|) per bin of this long
MERGE_S = 1.0
DRUM, HUB = "dyno_speed_mps", "wheel_speed_radps"


def event_spans(path: str | Path, *, dbc=None, channels: str | Path | ChannelMap | None = None,
                opt: EventOptions | None = None, before_s: float = 2.0, after_s: float = 1.0) -> np.ndarray:
    """The spans ((n, 2) rows (from, to), log time) of a CAN log that hold its braking events (see
    the module doc); one span of the log's first second when it has no candidate."""
    path = Path(path)
    opt = EventOptions() if opt is None else opt
    cmap = channels if isinstance(channels, ChannelMap) else load_map(channels)
    with collecting():  # pass 2 says what reading notices
        series, hub = _read(path, dbc, cmap)
    tv, vv = series[DRUM]
    cands = []
    for role, on in _BRAKE_ON.items():
        if role in series:
            tb, xb = series[role]
            brake = np.nan_to_num(xb, nan=-np.inf) > on(opt)
            cands += _spans(tb, brake & (np.interp(tb, tv, vv) > opt.moving_drum_mps), ~brake, tv, vv, opt)
    if not cands and hub is not None and not any(r in series for r in _BRAKE_ON):
        tb, lo, hi = hub
        slow = (lo < 2 * opt.lock_speed_radps) & (np.interp(tb, tv, vv) > opt.moving_drum_mps)
        cands = _spans(tb, slow, hi > 2 * opt.lock_speed_radps, tv, vv, opt)
    if not cands:
        return np.array([[tv[0], tv[0] + 1.0]])
    rows = sorted((a - before_s, b + after_s) for a, b in cands)
    out = [list(rows[0])]
    for a, b in rows[1:]:
        if a <= out[-1][1] + MERGE_S:
            out[-1][1] = max(out[-1][1], b)
        else:
            out.append([a, b])
    return np.array(out, np.float64)


def _spans(t: np.ndarray, cand: np.ndarray, free: np.ndarray, tv, vv, opt: EventOptions) -> list:
    """(from, to) per run of candidates: from the last ``free`` sample before it to the drum's stop
    after it (inf: the log ends first); the runs are split where candidates are MERGE_S apart."""
    idx = np.flatnonzero(cand)
    if not idx.size:
        return []
    breaks = np.flatnonzero(np.diff(t[idx]) > MERGE_S)
    firsts, lasts = idx[np.r_[0, breaks + 1]], idx[np.r_[breaks, idx.size - 1]]
    free_idx = np.flatnonzero(free)
    stopped = np.flatnonzero(np.nan_to_num(vv, nan=np.inf) < opt.stop_speed_mps)
    out = []
    for i, j in zip(firsts.tolist(), lasts.tolist(), strict=True):
        k = np.searchsorted(free_idx, i) - 1
        start = float(t[free_idx[k]]) if k >= 0 else -np.inf
        s = np.searchsorted(stopped, np.searchsorted(tv, t[j], side="right"))
        out.append((start, float(tv[stopped[s]]) if s < stopped.size else np.inf))
    return out


def _read(path: Path, dbc, cmap: ChannelMap):
    """The drum and brake roles (SI, whole) and the hub reduced to ``BIN_S`` bins, in one pass."""
    db = load_dbc(_find_dbc(path, dbc, read_manifest(path)))
    srcs = {r: [s for s in cmap.roles.get(r, ()) if s.signal] for r in (DRUM, *_BRAKE_ON, HUB)}
    wanted: dict[str, set[str]] = {}
    for r in (DRUM, *_BRAKE_ON):
        for s in srcs[r]:
            wanted.setdefault(s.signal.split(".")[0], set()).add(s.signal.split(".", 1)[1])
    hub_wanted = {s.signal.split(".")[0]: {s.signal.split(".", 1)[1]} for s in srcs[HUB]}
    dec = SignalDecoder(db, source=str(path), wanted=wanted)
    bins: list[tuple] = []
    units = {m.name: {s.name: s.unit or "" for s in m.signals} for m in db.messages}
    for raw in iter_frames(path):
        dec.add(raw)
        one = SignalDecoder(db, wanted=hub_wanted)  # this batch's hub only: reduced, then let go
        one.add(dataclasses.replace(raw, expected_frames=None))
        got = _pick(one.columns(), units, srcs[HUB], HUB)
        if got is not None:
            bins.append(_bins(*got))
    cols = dec.columns()
    series = {r: got for r in (DRUM, *_BRAKE_ON) if (got := _pick(cols, units, srcs[r], r)) is not None}
    hub = tuple(np.concatenate(x) for x in zip(*bins, strict=True)) if bins else None
    return series, hub


def _pick(cols: dict, units: dict, srcs: list, role: str):
    """(t, SI value) of the first of ``srcs`` the decoded columns hold (finite, sorted), else None."""
    for s in srcs:
        msg, sig = s.signal.split(".", 1)
        if msg in cols and sig in cols[msg]:
            unit = s.unit if s.unit is not None else units[msg].get(sig, "")
            t, v = cols[msg]["t_s"], cols[msg][sig] * (si_factor(unit, role, s.describe()) * s.sign)
            ok = np.isfinite(t) & np.isfinite(v)
            t, v = t[ok], v[ok]
            if t.size:
                order = np.argsort(t, kind="stable")
                return t[order], v[order]
    return None


def _bins(t: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(bin start time, smallest |w|, largest |w|) per BIN_S bin of the hub's samples."""
    k = np.floor(t / BIN_S).astype(np.int64)
    starts = np.flatnonzero(np.r_[True, k[1:] != k[:-1]])
    a = np.abs(w)
    return t[starts], np.minimum.reduceat(a, starts), np.maximum.reduceat(a, starts)
