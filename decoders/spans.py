"""A CAN log read only in stretches (``spans``): the ``Recording`` of ``open_recording`` with the
frames outside the spans left out as they stream past, so memory is bounded by the spans, not
the log (what ``replay/logs.py`` does with an hour-long log: the braking events' spans only).

The recording is the whole log's where it was read: times from the whole log's t0 (the first
frame of the mapped messages), the frame the spans one after the other (a span boundary breaks
the interpolation like a gap, but is not reported as one), and the whole log's gaps and lost
samples (``time_filter.StepTally``, counted over every frame) and notes (damage, unknown ids).
``Recording.spans`` says what was read; ``Recording.duration_s`` is the whole log's.

Given the ``Survey`` of a first pass over the whole log (``replay/analysis/event_spans.py``), the
whole log's facts are the survey's (steps, notes, unknown ids) and a BLF is inflated and parsed
only in the groups of containers that hold a frame in a span (``fast_can/blf_containers.py``): the
seconds follow the spans too. Assumed: every mapped message has a frame in the groups read (a
message sent only outside the events — once at the log's start, say — is not seen).
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import polars as pl

from .align import steps
from .can_frames import iter_frames
from .can_signals import SignalDecoder, load_dbc
from .channels import ChannelMap, load_map
from .errors import UnsupportedFormatError
from .fast_can.blf_containers import GroupIndex
from .formats import LogFormat, format_of, manifest_path
from .heap import release_free_heap
from .notes import collecting, reading
from .recording import (BASE_ROLE, Recording, _aligned, from_t0, _find_dbc, _Layout, _Roles, _Signals, _wanted,
                        read_manifest, roles_of)
from .prefetch import prefetch
from .time_filter import StepTally

SURVEY_GROUP_BYTES = 256 << 10  # the first pass's BLF groups (~16 s of the sample rig): what the second reads in


@dataclass(frozen=True)
class Survey:
    """What a first pass over the whole log saw, for the read of its spans: every mapped
    message's steps (``StepTally``, closed), what reading noticed (notes: damage, cuts, unknown
    ids), and where a BLF's frames lie (None: another format, read whole again)."""
    tallies: dict[str, StepTally]
    notes: tuple[tuple[str, type[Warning]], ...]
    index: GroupIndex | None


def tallied(cmap: ChannelMap) -> frozenset[str]:
    """The messages a survey tallies: every message the channel map names."""
    return frozenset(_wanted(cmap))


def open_spans(path: str | Path, spans_s: np.ndarray, *, dbc: str | Path | None = None,
               channels: str | Path | ChannelMap | None = None, survey: Survey | None = None,
               fmt: LogFormat | None = None) -> Recording:
    """The ``Recording`` of a CAN log's spans ``spans_s`` ((n, 2) rows (from, to), log time, sorted
    and disjoint) — see the module doc; ``dbc`` and ``channels`` as for ``open_recording``;
    ``survey``: the first pass's (the whole log's facts from it, a BLF read only where the spans are);
    ``fmt``: the log's format where the caller found it (``replay.logs.open_log``)."""
    path = Path(path)
    with reading() as notes:  # (an error that ends the read carries the notes made before it: they say why)
        notes.extend(() if survey is None else survey.notes)
        rec = _read(path, fmt or format_of(path), np.asarray(spans_s, np.float64).reshape(-1, 2), dbc, channels, survey)
    return dataclasses.replace(rec, notes=tuple(m for m, _ in notes))


def _read(path: Path, fmt: LogFormat, spans: np.ndarray, dbc, channels, survey: Survey | None) -> Recording:
    if not fmt.record.read_in_spans:
        raise UnsupportedFormatError(str(path), f"a {fmt.family} log is read whole, not in spans (a CAN log is)")
    cmap = channels if isinstance(channels, ChannelMap) else load_map(channels)
    meta = read_manifest(path)
    dbc_path = _find_dbc(path, dbc, meta)
    dec = _decode(path, fmt, load_dbc(dbc_path), _wanted(cmap), spans.ravel(), survey)
    release_free_heap()
    side = manifest_path(path)
    sig = _Signals(can=dec.messages, can_units=dec.units, can_ranges=dec.ranges, metadata=meta,
                   inputs=[str(side)] * side.exists() + [str(dbc_path)])
    roles = roles_of(path, sig, cmap)
    tallies = survey.tallies if survey is not None else dec.tallies
    tallies = {r: tallies[_message(ch.source)] for r, ch in roles.channels.items()}
    t0 = min(t.first_s for t in tallies.values())
    roles, layout = _span_layout(roles, t0, tallies, spans - t0)
    return Recording(
        path=str(path), frame=pl.DataFrame(_aligned(roles, layout)),
        series={r: pl.DataFrame({"t_s": t, "value": v}) for r, (t, v) in roles.series.items()},
        sources=roles.sources, metadata=roles.metadata, start_epoch_s=t0, gaps=layout.gaps, dropped=layout.dropped,
        inputs=roles.inputs, channels=roles.channels, spans=spans - t0,
        log_duration_s=tallies[BASE_ROLE].last_s - t0)


def _decode(path: Path, fmt: LogFormat, db, wanted: dict, bounds_s: np.ndarray, survey: Survey | None):
    """The frames in the spans decoded (``can_signals.decode_can`` with ``keep_s``); with a survey
    only the BLF groups holding them are read, and what reading notices is not said again (the
    survey said it of the whole log: a read of some groups would say it of them)."""
    plan = None if survey is None or survey.index is None else survey.index.plan(bounds_s)
    frames = iter_frames(path, fmt=fmt, plan=plan)
    dec = SignalDecoder(db, source=str(path), wanted=wanted, keep_s=bounds_s)
    for batch in prefetch(map(dec.prepare, frames if survey is None else _unsaid(frames))):
        dec.add_prepared(batch)
    if survey is not None:
        dec.unknown.clear()  # counted over the whole log by the survey, and said there
    return dec.result(as_arrays=True)


def _unsaid(batches):
    """The batches, the notes reading them makes let go."""
    it = iter(batches)
    while True:
        with collecting():
            batch = next(it, None)
        if batch is None:
            return
        yield batch


def _message(source: str) -> str:
    """The message of a ``Source.describe()`` of a CAN signal."""
    return source.removeprefix("CAN signal ").split(".", 1)[0]


def span_gaps(t: np.ndarray, spans: np.ndarray) -> np.ndarray:
    """Indices i (sorted) where t[i] -> t[i+1] is a gap of the series read in spans: its own gaps
    (``align.steps``) and every step from one span to the next."""
    gi = steps(t)[0]
    which = np.searchsorted(spans.ravel(), t, side="right") // 2
    cross = np.flatnonzero(np.diff(which) != 0)
    return np.union1d(gi, cross).astype(np.int64)


def _span_layout(roles: _Roles, t0: float, tallies: dict[str, StepTally],
                 spans: np.ndarray) -> tuple[_Roles, _Layout]:
    """``recording._layout`` for a log read in spans: times from the whole log's t0 (shifted in
    place), the gaps the alignment breaks at (``span_gaps``), the whole log's gaps and lost samples
    as reported (from the tallies)."""
    series = from_t0(roles.series, t0)
    found: dict[int, np.ndarray] = {}
    gap_idx, gaps, dropped = {}, {}, {}
    for role, (t, _) in series.items():
        if id(t) not in found:
            found[id(t)] = span_gaps(t, spans)
        gap_idx[role] = found[id(t)]
        tally = tallies[role]
        if tally.gaps:
            gaps[role] = np.asarray(tally.gaps, np.float64) - t0
        if np.isfinite(tally.period_s):
            dropped[role] = tally.dropped
    return dataclasses.replace(roles, series=series), _Layout(t0, gap_idx, gaps, dropped)
