"""Where a long CAN log's braking events can be (pass 1 of reading it in spans: replay/logs.py):
one cheap pass over the drum, the brake and the hub, each reduced batch by batch to ``BIN_S`` bins
of its smallest and largest value (|speed| for the hub), no aligned frame: memory grows by ~24
bytes a bin and role (~70 MB for 10 hours), not with the frames.

A lock (events.py) needs the drum turning and, with a brake channel, the brake on; without one,
the hub still. So a candidate is a brake bin with a sample above its threshold while the drum
turns faster than ``moving_drum_mps`` (each brake role), or, without a brake channel, a hub bin
whose smallest |speed| is under twice ``lock_speed_radps`` while the drum turns. A span runs from
the last bin with a brake sample at or below the threshold before the candidates (without a brake:
the last bin in which the hub turned freely, above twice ``lock_speed_radps``) to the end of the
drum's first bin with a sample below ``stop_speed_mps`` after them, widened by ``before_s`` /
``after_s``; spans closer than ``MERGE_S`` are one. A bin is dated by its first sample, and its
samples lie within ``BIN_S`` after that: each span holds what the samples' own would (a little
more). Everything ``find_events`` looks at for an event lies inside its span.

The same pass surveys the whole log for the read of the spans (``decoders.spans.Survey``): every
mapped message's steps, what reading noticed, and (a BLF) where each group of containers' frames lie.
"""
from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from ...decoders.can_frames import iter_frames
from ...decoders.can_signals import SignalDecoder, load_dbc
from ...decoders.channels import ChannelMap, load_map, si_factor
from ...decoders.fast_can.blf_containers import GroupIndex
from ...decoders.notes import collecting
from ...decoders.prefetch import prefetch
from ...decoders.recording import _find_dbc, read_manifest
from ...decoders.spans import SURVEY_GROUP_BYTES, Survey, tallied
from .events import _BRAKE_ON, EventOptions

BIN_S = 0.05  # each role is kept as (bin, smallest, largest value) per bin of this long
MERGE_S = 1.0
DRUM, HUB = "dyno_speed_mps", "wheel_speed_radps"


def event_spans(path: str | Path, *, dbc=None, channels: str | Path | ChannelMap | None = None,
                opt: EventOptions | None = None, before_s: float = 2.0, after_s: float = 1.0,
                fmt=None) -> tuple[np.ndarray, Survey]:
    """The spans ((n, 2) rows (from, to), log time) of a CAN log that hold its braking events (see
    the module doc; one span of the log's first second when it has no candidate) and the survey
    of the whole log for reading them (``decoders.spans.open_spans``); ``fmt``: the log's
    ``LogFormat`` where the caller found it (else from its name)."""
    path = Path(path)
    opt = EventOptions() if opt is None else opt
    cmap = channels if isinstance(channels, ChannelMap) else load_map(channels)
    with collecting() as notes:  # said by the read of the spans, from the survey
        series, hub, tallies, index = _read(path, fmt, dbc, cmap)
    survey = Survey(tallies, tuple(notes), index)
    return _find(series, hub, opt, before_s, after_s), survey


def _find(series: dict, hub, opt: EventOptions, before_s: float, after_s: float) -> np.ndarray:
    tv, vlo, vhi = series[DRUM]
    cands = []
    for role, on in _BRAKE_ON.items():
        if role in series:
            tb, lo, hi = series[role]
            moving = np.interp(tb, tv, vhi) > opt.moving_drum_mps
            cands += _spans(tb, (hi > on(opt)) & moving, ~(lo > on(opt)), series[DRUM], opt)
    if not cands and hub is not None and not any(r in series for r in _BRAKE_ON):
        tb, lo, hi = hub
        slow = (lo < 2 * opt.lock_speed_radps) & (np.interp(tb, tv, vhi) > opt.moving_drum_mps)
        cands = _spans(tb, slow, hi > 2 * opt.lock_speed_radps, series[DRUM], opt)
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


def _spans(t: np.ndarray, cand: np.ndarray, free: np.ndarray, drum, opt: EventOptions) -> list:
    """(from, to) per run of candidate bins: from the start of the last ``free`` bin before it to
    the end of the drum's first bin with a sample below ``stop_speed_mps`` after it (inf: the log
    ends first); the runs are split where candidates are MERGE_S apart. A bin's start is at or
    before its samples and start + BIN_S after them: a span holds what the samples' would."""
    idx = np.flatnonzero(cand)
    if not idx.size:
        return []
    tv, vlo, _ = drum
    breaks = np.flatnonzero(np.diff(t[idx]) > MERGE_S)
    firsts, lasts = idx[np.r_[0, breaks + 1]], idx[np.r_[breaks, idx.size - 1]]
    free_idx = np.flatnonzero(free)
    stopped = np.flatnonzero(vlo < opt.stop_speed_mps)
    out = []
    for i, j in zip(firsts.tolist(), lasts.tolist(), strict=True):
        k = np.searchsorted(free_idx, i) - 1
        start = float(t[free_idx[k]]) if k >= 0 else -np.inf
        # the first drum bin starting after the candidate bin's end: its samples follow the candidate's
        s = np.searchsorted(stopped, np.searchsorted(tv, t[j] + BIN_S, side="right"))
        out.append((start, float(tv[stopped[s]] + BIN_S) if s < stopped.size else np.inf))
    return out


def _read(path: Path, fmt, dbc, cmap: ChannelMap):
    """The drum, brake and hub roles reduced batch by batch to ``BIN_S`` bins (``_bins``), in one
    pass that surveys the whole log too (every mapped message tallied, the BLF's group index)."""
    db = load_dbc(_find_dbc(path, dbc, read_manifest(path)))
    roles = (DRUM, *_BRAKE_ON, HUB)
    srcs = {r: [s for s in cmap.roles.get(r, ()) if s.signal] for r in roles}
    wanted: dict[str, set[str]] = {}
    for r in roles:
        for s in srcs[r]:
            wanted.setdefault(s.signal.split(".")[0], set()).add(s.signal.split(".", 1)[1])
    dec = SignalDecoder(db, source=str(path), wanted=wanted, tally=tallied(cmap))
    units = {m.name: {s.name: s.unit or "" for s in m.signals} for m in db.messages}
    index = GroupIndex(SURVEY_GROUP_BYTES)
    bins: dict[str, list] = {r: [] for r in roles}

    def matched(raw):  # a batch's own columns (not sized for the whole log: each batch's are let go)
        return dec.prepare(dataclasses.replace(raw, expected_frames=None))

    for batch in prefetch(map(matched, iter_frames(path, fmt=fmt, index=index))):
        dec.add_prepared(batch)
        cols = dec.columns()
        for r in roles:
            got = _pick(cols, units, srcs[r], r)
            if got is not None:
                bins[r].append((got[0], *_bins(*got[1:], absolute=r == HUB)))
    dec.short.clear()  # the read of the spans says which frames are short, of all the messages it decodes
    decoded = dec.result(as_arrays=True)  # notes the unknown ids, of the whole log
    series = {r: _joined(b) for r, b in bins.items() if b}
    return series, series.pop(HUB, None), decoded.tallies, index if index.complete else None


def _joined(parts: list) -> tuple:
    """One role's bins of every batch, from its first source any batch had (a batch without it
    picked another: those bins are left out)."""
    best = min(p[0] for p in parts)
    return tuple(np.concatenate(x) for x in zip(*(p[1:] for p in parts if p[0] == best), strict=True))


def _pick(cols: dict, units: dict, srcs: list, role: str):
    """(which source, t, SI value) of the first of ``srcs`` the decoded columns hold (finite,
    sorted), else None."""
    for which, s in enumerate(srcs):
        msg, sig = s.signal.split(".", 1)
        if msg in cols and sig in cols[msg]:
            unit = s.unit if s.unit is not None else units[msg].get(sig, "")
            t, v = cols[msg]["t_s"], cols[msg][sig] * (si_factor(unit, role, s.describe()) * s.sign)
            ok = np.isfinite(t) & np.isfinite(v)
            t, v = t[ok], v[ok]
            if t.size:
                if np.any(t[1:] < t[:-1]):
                    order = np.argsort(t, kind="stable")
                    t, v = t[order], v[order]
                return which, t, v
    return None


def _bins(t: np.ndarray, w: np.ndarray, *, absolute: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(the bin's first sample's time, smallest w, largest w) per BIN_S bin of a role's samples
    (``absolute``: of |w|, the hub's speed either way round)."""
    k = np.floor(t / BIN_S).astype(np.int64)
    starts = np.flatnonzero(np.r_[True, k[1:] != k[:-1]])
    a = np.abs(w) if absolute else w
    return t[starts], np.minimum.reduceat(a, starts), np.maximum.reduceat(a, starts)
