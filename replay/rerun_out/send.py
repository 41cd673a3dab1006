"""Analysis -> Rerun, column-wise: every series goes out in one ``send_columns`` call (the
per-sample ``rr.log`` path is only the benchmark's baseline)."""
from __future__ import annotations

import dataclasses

import numpy as np
import rerun as rr

from ...decoders.recording import Recording

from ..analysis.analyze import Analysis, EventAnalysis
from ..analysis.result import measured_text, model_text, number
from ..analysis.picture import sigma_of_speed
from .plot2d import send_sigma_of_speed
from .layout import (ENVELOPE, EVENTS, MEASURED, MODEL, MODEL_UNDER, SIGNAL_STYLE, SIGNALS, SUMMARY, TIMELINE,
                     VERDICT, WALL_TIMELINE, ZERO, event_root)

ABSOLUTE_AFTER_S = 1e8  # log times beyond this are Unix seconds (1973 on): also give a wall-clock timeline
# A long series goes out this many samples at a time, the stream flushed after each: Rerun encodes
# and writes a piece before the next is handed over, so an hour-long log's .rrd is written in
# bounded memory (an hour of 1 kHz channels in one call held ~1 GB more than the analysis).
SEND_CHUNK_SAMPLES = 1 << 16


def _indexes(rec: Recording, t_s: np.ndarray) -> list:
    idx = [rr.TimeColumn(TIMELINE, duration=t_s)]
    if rec.start_epoch_s > ABSOLUTE_AFTER_S:
        idx.append(rr.TimeColumn(WALL_TIMELINE, timestamp=rec.start_epoch_s + t_s))
    return idx


def style(stream, path: str, name: str, color, *, points: bool = False, width: float = 1.5,
          marker_size: float = 3.0) -> None:
    """A series' legend name and colour (static): a line, or points when ``points``."""
    if points:
        rr.log(path, rr.SeriesPoints(names=name, colors=[color], marker_sizes=[marker_size]), static=True,
               recording=stream)
    else:
        rr.log(path, rr.SeriesLines(names=name, colors=[color], widths=[width]), static=True, recording=stream)


def scalars(stream, rec: Recording, path: str, t_s, values) -> None:
    """Sends the series ``values`` at times ``t_s`` (s from the log's start) to ``path``, in pieces of
    ``SEND_CHUNK_SAMPLES``, on the log's timelines."""
    t_s = np.asarray(t_s, float)
    if t_s.size == 0:
        return
    values = np.asarray(values, float)
    for lo in range(0, t_s.size, SEND_CHUNK_SAMPLES):  # a piece at a time (SEND_CHUNK_SAMPLES)
        hi = lo + SEND_CHUNK_SAMPLES
        rr.send_columns(path, indexes=_indexes(rec, t_s[lo:hi]),
                        columns=rr.Scalars.columns(scalars=values[lo:hi]), recording=stream)
        if t_s.size > SEND_CHUNK_SAMPLES:
            stream.flush()


def _with_gap_breaks(t: np.ndarray, v: np.ndarray, spans) -> tuple[np.ndarray, np.ndarray]:
    """Insert a NaN just after each gap start so the plotted line breaks instead of bridging it."""
    if not spans:
        return t, v
    starts = np.array([a for a, _ in spans])
    at = np.searchsorted(t, starts, side="right")
    return np.insert(t, at, starts + 1e-9), np.insert(v, at, np.nan)


def send_properties(stream, analysis: Analysis) -> None:
    """Sends the recording's properties: the tire's and rig's parameters, the log's file, channels and
    metadata."""
    def fields(obj) -> dict:
        out = {}
        for f in dataclasses.fields(obj):
            if not f.compare:
                continue
            val = getattr(obj, f.name)
            if dataclasses.is_dataclass(val):
                for k, x in fields(val).items():
                    out[f"{f.name}.{k}"] = x
            elif val is not None:
                out[f.name] = val
        return out

    rr.send_property("tire", rr.AnyValues(**fields(analysis.tire)), recording=stream)
    rr.send_property("rig", rr.AnyValues(**fields(analysis.rig)), recording=stream)
    rec = analysis.recording
    rr.send_property("source", rr.AnyValues(file=rec.path, **{f"channel.{k}": v for k, v in rec.sources.items()},
                                            **{f"meta.{k}": v for k, v in rec.metadata.items()}), recording=stream)


def send_signal_styles(stream, rec: Recording) -> None:
    """Sends the legend name and colour of every role's series under ``/signals``."""
    for role in rec.series:
        label, color = SIGNAL_STYLE.get(role, (role, (100, 100, 100)))
        style(stream, f"{SIGNALS}/{role}", label, color)


def send_signals(stream, rec: Recording, *, t_from_s: float = -np.inf, t_to_s: float = np.inf) -> None:
    """Each role's own samples in [t_from_s, t_to_s) (the whole log by default)."""
    for role, table in rec.series.items():
        t, v = table["t_s"].to_numpy(), table["value"].to_numpy()
        if t.size and not (t[0] >= t_from_s and t[-1] < t_to_s):  # a part of it: copies of that part only
            m = (t >= t_from_s) & (t < t_to_s)
            t, v = t[m], v[m]
        spans = [s for s in rec.gaps.get(role, []) if t_from_s <= s[0] < t_to_s]
        tt, vv = _with_gap_breaks(t, v, spans)
        scalars(stream, rec, f"{SIGNALS}/{role}", tt, vv)


def send_event(stream, rec: Recording, ea: EventAnalysis, *, warnings: tuple[str, ...] = ()) -> None:
    """One event's entities (layout.py), and its answer in a line (``warnings``: the log's, in words)."""
    root = event_root(ea.event.index)
    m, osc, g = ea.model, ea.oscillation, ea.growth
    f = rec.frame
    sl = slice(ea.event.i_lock, ea.event.i_end)
    # the measured samples as points: a plot draws points over lines, so the measurement is on top
    style(stream, f"{root}/ring_speed_radps/measured", f"event {ea.event.index}: ring speed measured [rad/s]", MEASURED,
          points=True, marker_size=1.2)
    scalars(stream, rec, f"{root}/ring_speed_radps/measured", f["t_s"].to_numpy()[sl], f["ring_speed_radps"].to_numpy()[sl])
    style(stream, f"{root}/ring_speed_radps/model", f"event {ea.event.index}: ring speed model [rad/s]", MODEL_UNDER,
          width=4.0)
    scalars(stream, rec, f"{root}/ring_speed_radps/model", m.t_s, m.ring_speed_radps)
    style(stream, f"{root}/ring_speed_radps/band", f"event {ea.event.index}: torsional mode (band-pass) [rad/s]",
          (23, 190, 207), width=1.0)
    scalars(stream, rec, f"{root}/ring_speed_radps/band", osc.t_s, osc.band_radps)
    for name, sign in (("envelope", 1.0), ("envelope_neg", -1.0)):
        style(stream, f"{root}/ring_speed_radps/{name}", f"event {ea.event.index}: envelope [rad/s]", ENVELOPE)
        scalars(stream, rec, f"{root}/ring_speed_radps/{name}", osc.t_s, sign * osc.envelope_radps)
    send_growth(stream, rec, ea.event.index, g)
    style(stream, f"{root}/sigma_per_s/model", f"event {ea.event.index}: sigma model [1/s]", MODEL_UNDER, width=4.0)
    scalars(stream, rec, f"{root}/sigma_per_s/model", m.sigma_t_s, m.sigma_per_s)
    style(stream, f"{root}/sigma_per_s/zero", "sigma = 0", ZERO, width=1.0)
    scalars(stream, rec, f"{root}/sigma_per_s/zero", [m.t_s[0], m.t_s[-1]], [0.0, 0.0])
    style(stream, f"{root}/frequency_hz/model", f"event {ea.event.index}: mode frequency model [Hz]", MODEL)
    scalars(stream, rec, f"{root}/frequency_hz/model", m.sigma_t_s, m.frequency_hz)
    send_sigma_of_speed(stream, f"{root}/sigma_vs_speed", sigma_of_speed(ea))
    from .views import send_event_views  # (views sends through this module's scalars and style)

    send_event_views(stream, rec, ea)
    send_event_log(stream, rec, ea)
    send_verdict(stream, ea.summary(), warnings=warnings)


def send_growth(stream, rec: Recording, index: int, g, *, first: bool = True, name: str = "measured",
                root: str | None = None) -> None:
    """sigma_meas and its 2-se band; ``name="live"`` for the causal estimate sent during a live replay;
    ``root``: under another root than the event's (a live session's fixed ``/live`` views)."""
    path = f"{root or event_root(index)}/sigma_per_s/{name}"
    if first:
        # the windows' estimates as points: distinct from the model's line, and drawn over it
        style(stream, path, f"event {index}: sigma {name} [1/s]", MEASURED if name == "measured" else (140, 86, 75),
              points=True, marker_size=2.5)
        for side in ("upper", "lower"):
            style(stream, f"{path}/{side}", f"event {index}: sigma {name} +-2 se [1/s]", (158, 202, 225), width=1.0)
    scalars(stream, rec, path, g.t_s, g.sigma_per_s)
    scalars(stream, rec, f"{path}/upper", g.t_s, g.sigma_per_s + 2 * g.sigma_se_per_s)
    scalars(stream, rec, f"{path}/lower", g.t_s, g.sigma_per_s - 2 * g.sigma_se_per_s)


def send_event_log(stream, rec: Recording, ea: EventAnalysis) -> None:
    """Sends an event's moments to the text log: brake, lock, hub at rest, drum stop, and its v*."""
    e = ea.event
    items = []
    if e.t_brake_s is not None:
        items.append((e.t_brake_s, f"event {e.index}: brake applied", "INFO"))
    items.append((e.t_lock_s, f"event {e.index}: wheel locked at {e.v_lock_mps:.2f} m/s", "INFO"))
    if e.t_rest_s > e.t_lock_s:
        items.append((e.t_rest_s, f"event {e.index}: hub at rest ({1e3 * (e.t_rest_s - e.t_lock_s):.0f} ms after the lock)",
                      "INFO"))
    if e.t_stop_s is not None:
        items.append((e.t_stop_s, f"event {e.index}: drum stopped", "INFO"))
    s = ea.summary()
    items.append((e.t_stop_s or e.t_lock_s, f"event {e.index}: v* measured {measured_text(s)}, model {model_text(s)}",
                  "INFO"))
    send_text_log(stream, rec, items)


def send_text_log(stream, rec: Recording, items) -> None:
    """Sends ``items`` ((t_s, text, level) each) to the text log ``/events``."""
    if not items:
        return
    t = np.array([x[0] for x in items], float)
    rr.send_columns(EVENTS, indexes=_indexes(rec, t),
                    columns=rr.TextLog.columns(text=[x[1] for x in items], level=[x[2] for x in items]),
                    recording=stream)


def send_gaps(stream, rec: Recording) -> None:
    """Sends every gap of the recording's roles to the text log as a warning, in time order."""
    items = [(a, f"gap in {role}: no samples from {a:.3f} to {b:.3f} s (left empty)", "WARN")
             for role, spans in rec.gaps.items() for a, b in spans]
    send_text_log(stream, rec, sorted(items))


def summary_markdown(analysis: Analysis) -> str:
    """The summary of ``analysis`` as Markdown: the warnings first, then a table per event (v*, status,
    peak sigma, the model's fit), measured beside the model, then the notes."""
    s = analysis.summary()
    lines = [f"# {s.tire} on {s.rig}", "", f"`{s.file}` — {s.duration_s:.2f} s"
             + (f", test {s.test_id}" if s.test_id else ""), ""]
    if s.warnings:  # first: a reviewer of the .rrd sees what is wrong before the numbers
        lines += [f"## Warnings ({len(s.warnings)})", ""]
        lines += [f"- **{w.code}**: {w.message}" if w.code != "reading" else f"- {w.message}" for w in s.warnings]
        lines.append("")
    if not s.events:
        lines.append("**No braking event** in this log.")
    for e in s.events:
        lines += [f"## Event {e.event}: lock at t = {e.t_lock_s:.3f} s, {e.v_lock_mps:.2f} m/s, "
                  f"F_z = {e.normal_load_n:.0f} N", "",
                  "| | measured | model |", "|---|---|---|",
                  f"| v* | {measured_text(e)} | {model_text(e)} |",
                  f"| status | {e.v_star_measured_status} ({e.v_star_measured_method}) | {e.model_status} |",
                  f"| peak sigma [1/s] | {number(e.peak_sigma_measured_per_s)} | {number(e.peak_sigma_model_per_s)} |",
                  f"| mode frequency [Hz] | | {number(e.mode_frequency_hz, '.1f')} |",
                  *([f"| v* of the model refitted to the amplitude (the model's) | | "
                     f"{number(e.v_star_model_fitted_mps)} m/s |"] if e.v_star_model_fitted_mps is not None else []),
                  f"| ring speed, RMS(measured - model) / RMS(measured), 1 s | | "
                  f"{number(None if e.model_rms_error_ratio is None else 100 * e.model_rms_error_ratio, '.1f')} % |",
                  f"| sigma, RMS(measured - model) over the whole event [1/s] | | "
                  f"{number(e.sigma_rms_difference_per_s, '.3f')} |",
                  "", f"_{e.v_star_measured_note}_", ""]
    if s.notes:
        lines += ["## Notes", *[f"- {n}" for n in s.notes]]
    return "\n".join(lines)


def send_summary(stream, analysis: Analysis) -> None:
    """Sends ``summary_markdown`` of ``analysis`` as the static summary document."""
    rr.log(SUMMARY, rr.TextDocument(summary_markdown(analysis), media_type=rr.MediaType.MARKDOWN), static=True,
           recording=stream)


def send_analysis(stream, analysis: Analysis, *, log_signals: tuple[str, ...] = ("*",)) -> None:
    """Send a whole analysis to a Rerun stream: properties, the signals, the gaps, each
    event's entities, the summary, and every signal of the log matching ``log_signals``
    (log_signals.py; entity paths: ``layout.py``)."""
    rec = analysis.recording
    send_properties(stream, analysis)
    send_signal_styles(stream, rec)
    send_signals(stream, rec)
    send_gaps(stream, rec)
    warned = warning_texts(analysis)
    for ea in analysis.events:
        send_event(stream, rec, ea, warnings=warned)
    send_summary(stream, analysis)
    from .log_signals import send_log_signals

    send_log_signals(stream, rec, only=log_signals)


def warning_texts(analysis) -> tuple[str, ...]:
    """The log's warnings as the verdict lines say them (``[code] message`` for a check's)."""
    return tuple(w.message if w.code == "reading" else f"[{w.code}] {w.message}" for w in analysis.summary().warnings)


def send_verdict(stream, e, *, warnings: tuple[str, ...] = ()) -> None:
    """The event's answer in one line above its plots (verdict.py)."""
    from .verdict import verdict_markdown

    rr.log(f"{event_root(e.event)}/{VERDICT}", rr.TextDocument(verdict_markdown(e, warnings=warnings),
                                                               media_type=rr.MediaType.MARKDOWN),
           static=True, recording=stream)
