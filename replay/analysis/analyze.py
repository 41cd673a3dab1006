"""One recording, analyzed: every braking event with the model beside it, sigma_meas, and
v* from the data and the model. ``analyze`` is what ``rigreplay analyze`` prints and what the
Rerun layer draws."""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ...decoders.recording import Recording
from ...models import Rig, Tire, load_rig, load_tire
from ...models.stability import growth_rate
from ..errors import ReplayError
from ..remote import beside, fetched

from .checks import Check, run_checks
from .events import BrakingEvent, EventOptions, find_events, for_rig
from .model_alongside import ModelOptions, ModelRun, run_alongside
from .estimator import Estimate, estimate
from .mode_model import ModeModel, mode_model
from .nonlinear import fit_nonlinear
from .oscillation import GrowthSeries, Oscillation, EstimatorOptions, VStar, band_pass
from .result import EventResult, LogResult


@dataclass(frozen=True)
class AnalysisOptions:
    """What ``analyze`` may be told: how events are found, how the oscillation is estimated, how the
    model is run beside it, and how many processes analyze a long log's events."""

    events: EventOptions = EventOptions()
    oscillation: EstimatorOptions = EstimatorOptions()
    model: ModelOptions = ModelOptions()
    # processes beside the caller for a long log's events (event_workers.py; None: one fewer than the cores)
    event_workers: int | None = None


# the model alongside's solver outcome in a reviewer's words (models/rosenbrock.STATUS_MESSAGES)
MODEL_RUN_WORDS = {"reached the end of the interval": "ran through the event",
                   "the drum came to rest": "ran until the drum stopped"}


@dataclass(frozen=True)
class EventAnalysis:
    """One braking event analyzed: the event, the model run beside it, the measured oscillation,
    its growth rate and v*, the estimate they came from and the model's modes it used.
    ``summary()`` is its typed result."""

    event: BrakingEvent
    model: ModelRun
    oscillation: Oscillation
    growth: GrowthSeries
    v_star_measured: VStar
    estimate: Estimate
    modes: ModeModel  # the model's view of the growth mode the estimate used

    model_rms_error_ratio: float | None = None  # RMS(measured - model) / RMS(measured), first second after rest

    def summary(self) -> EventResult:
        """The event's typed result: its times and speeds, v* measured and of the model, the peak
        growth rates and the model alongside's misfit."""
        g, m, vs = self.growth, self.model, self.v_star_measured
        # the model's peak over the speeds the measurement covers (down to the floor), for comparison
        fin = np.isfinite(m.sigma_per_s) & (m.sigma_t_s <= self.oscillation.t_s[-1])
        return EventResult(
            event=self.event.index, t_brake_s=self.event.t_brake_s, t_lock_s=self.event.t_lock_s,
            t_rest_s=self.event.t_rest_s, t_stop_s=self.event.t_stop_s, v_lock_mps=self.event.v_lock_mps,
            v_rest_mps=self.event.v_rest_mps,
            v0_mps=self.event.v_brake_mps, normal_load_n=m.normal_load_n, v_star_measured_status=vs.status,
            v_star_measured_note=vs.reason, v_star_measured_method=vs.method, v_star_measured_from=vs.measured_from,
            v_star_measured_mps=vs.v_star_mps,
            v_star_measured_ci_mps=tuple(vs.ci_mps) if vs.ci_mps else None, v_star_measured_bound_mps=vs.bound_mps,
            amplitude_to_noise=vs.amplitude_to_noise, v_star_model_mps=m.v_star_mps,
            v_star_model_ci_mps=tuple(m.v_star_ci_mps) if m.v_star_ci_mps else None,
            v_star_model_sd_from_parameters_mps=m.v_star_sd_from_parameters_mps,
            peak_sigma_measured_per_s=float(np.max(g.sigma_per_s)) if g.sigma_per_s.size else None,
            peak_sigma_model_per_s=float(np.max(m.sigma_per_s[fin])) if fin.any() else None,
            mode_frequency_hz=self.oscillation.frequency_hz, model_status=MODEL_RUN_WORDS.get(m.status, f"stopped early: {m.status}"),
            model_rms_error_ratio=self.model_rms_error_ratio, sigma_rms_difference_per_s=self._sigma_difference(),
            **self._model_fitted())

    def _sigma_difference(self) -> float | None:
        """RMS of the measured growth rate minus the model's at the same speeds, over every window of
        the event (the model alongside's ring speed is compared over its first second only)."""
        g = self.growth
        ok = np.isfinite(g.sigma_per_s) & np.isfinite(g.v_mps)
        if ok.sum() < 3:
            return None
        d = g.sigma_per_s[ok] - self.modes.sigma(g.v_mps[ok])
        return float(np.sqrt(np.mean(d ** 2)))

    def _model_fitted(self) -> dict:
        nl = self.estimate.nonlinear
        if nl is None or nl.v_star_mps is None:
            return {}
        sd = nl.v_star_sd_mps
        ci = (nl.v_star_mps - 1.96 * sd, nl.v_star_mps + 1.96 * sd) if sd is not None and np.isfinite(sd) else None
        return {"v_star_model_fitted_mps": nl.v_star_mps, "v_star_model_fitted_ci_mps": ci}


@dataclass(frozen=True)
class Analysis:
    """One recording analyzed: its events (each with the model beside it and the measured estimate),
    the tire and rig it was analyzed with, what reading noticed and what the checks found.
    ``summary()`` is the typed result every output is made from."""

    recording: Recording
    tire: Tire
    rig: Rig
    events: list[EventAnalysis]
    notes: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)  # what reading the log noticed (Recording.notes)
    checks: tuple[Check, ...] = ()  # plausible mistakes in the map, the files or the log (checks.py)

    def summary(self) -> LogResult:
        """The log's typed result: every event's summary, the notes, and the warnings (what reading
        noticed, code ``reading``, then the checks' findings)."""
        test_id = self.recording.metadata.get("test_id")
        warned = tuple(Check("reading", w) for w in self.warnings) + tuple(self.checks)
        return LogResult(str(self.recording.path), self.tire.name, self.rig.name,
                         None if test_id is None else str(test_id), float(self.recording.duration_s),
                         tuple(e.summary() for e in self.events), tuple(self.notes), warned)


def resolve_parameters(rec: Recording, tire: str | Path | None, rig: str | Path | None, *,
                       metadata_first: bool = False) -> tuple[Tire, Rig]:
    """Tire and rig files from the flags, else from the log's manifest / MCAP metadata (paths
    there are relative to the log). ``metadata_first`` (a batch): the log's own files win and the
    flags are for logs whose metadata names none."""
    base = Path(rec.path).parent
    out = []
    for flag, key, loader, what in ((tire, "tire_file", load_tire, "tire"), (rig, "rig_file", load_rig, "rig")):
        if flag is not None and not (metadata_first and rec.metadata.get(key)):
            out.append(loader(flag))
        elif rec.metadata.get(key):
            name = rec.metadata[key]
            if fetched(rec.path) and not beside(name):  # a remote log reads only files beside it
                raise ReplayError(rec.path, f"its metadata names {key} = {name!r}, not a file beside the log: a "
                                            f"remote log reads only files beside it (pass --{what} FILE.toml)")
            out.append(loader(base / name))
        else:
            raise ReplayError(rec.path, f"no {what} parameters: pass --{what} FILE.toml (the log's metadata names "
                                        f"no {key})")
    return out[0], out[1]


def event_slice(frame, ev: BrakingEvent, opt: EstimatorOptions) -> slice:
    """From the hub at rest (the locked phase, events.py) to where the drum falls below half the
    lowest analyzed speed (the stop's own transient is not the tire's oscillation)."""
    v_ev = frame["dyno_speed_mps"].to_numpy()[ev.i_rest: ev.i_end]
    below = np.flatnonzero(np.nan_to_num(v_ev, nan=np.inf) < 0.5 * opt.v_min_mps)
    i_cut = ev.i_rest + (int(below[0]) if below.size else v_ev.size)
    return slice(ev.i_rest, i_cut if i_cut - ev.i_rest >= 50 else ev.i_end)


def analyze_event(tire: Tire, rig: Rig, f, ev: BrakingEvent, run: ModelRun, opt: AnalysisOptions) -> EventAnalysis:
    """The measured oscillation of one event beside its model run."""
    sl = event_slice(f, ev, opt.oscillation)
    t = f["t_s"].to_numpy()[sl]
    ring = f["ring_speed_radps"].to_numpy()[sl]
    v = f["dyno_speed_mps"].to_numpy()[sl]
    mm = mode_model(tire, rig, model=opt.model.model, normal_load_n=run.normal_load_n,
                    v_max_mps=float(np.nanmax(v)) if np.isfinite(v).any() else 1.0, passage=opt.oscillation.passage_terms)
    hub = f["wheel_speed_radps"].to_numpy()[sl] if "wheel_speed_radps" in f.columns else None
    est = estimate(t, ring, t, v, mm, opt.oscillation, log_ends_mid_event=ev.t_stop_s is None,
                   nonlinear=lambda a: _nonlinear(tire, rig, run, t, a, mm, opt.oscillation),
                   hub_radps=hub if hub is not None and np.isfinite(hub).sum() >= 0.5 * hub.size else None)
    freq = float(np.median(est.amplitude.frequency_hz)) if est.amplitude.t_s.size else (
        run.frequency_at_lock_hz if math.isfinite(run.frequency_at_lock_hz) else 15.0)
    tb, band = band_pass(t, ring, freq, opt.oscillation)
    a = est.amplitude
    env = (np.interp(tb, a.t_s, a.amplitude_radps, left=np.nan, right=np.nan) if a.t_s.size
           else np.full(tb.size, np.nan))
    return EventAnalysis(ev, run, Oscillation(tb, band, env, freq), est.growth, est.v_star, est, mm,
                         rms_error_ratio(f, ev, run))


def _one_event(tire: Tire, rig: Rig, f, ev: BrakingEvent, opt: AnalysisOptions) -> EventAnalysis:
    """One event: the model beside it, then the measured oscillation."""
    return analyze_event(tire, rig, f, ev, run_alongside(tire, rig, f, ev.i_rest, ev.i_end, opt.model), opt)


def rms_error_ratio(frame, ev: BrakingEvent, run: ModelRun, *, span_s: float = 1.0) -> float | None:
    """RMS(measured - model) / RMS(measured) of the ring speed over ``span_s`` from the run's start."""
    t = frame["t_s"].to_numpy()[ev.i_rest:ev.i_end]
    ring = frame["ring_speed_radps"].to_numpy()[ev.i_rest:ev.i_end]
    m = (t - t[0] <= span_s) & np.isfinite(ring) & np.isfinite(run.ring_speed_radps)
    if m.sum() < 10:
        return None
    sig = float(np.sqrt(np.mean(ring[m] ** 2)))
    return float(np.sqrt(np.mean((run.ring_speed_radps[m] - ring[m]) ** 2)) / sig) if sig > 0 else None


def _nonlinear(tire: Tire, rig: Rig, run: ModelRun, t_s, a, mm: ModeModel, opt: EstimatorOptions):
    """The nonlinear model fitted to a large oscillation, and its sigma(v) on the windows (the
    growth rate the fitted model has there; se from the fitted factor's)."""
    nl = fit_nonlinear(tire, rig, run, t_s, a, mm, opt)
    if nl is None:
        return None
    keep = np.isfinite(a.v_mps) & (a.v_mps >= opt.v_min_mps)
    v = a.v_mps[keep]

    def sigma(factor: float) -> np.ndarray:
        t = dataclasses.replace(tire, ct_nms_per_rad=tire.ct_nms_per_rad * factor)
        return growth_rate(t, rig, v, model=run.model, normal_load_n=run.normal_load_n).sigma_per_s

    s = sigma(nl.ct_factor)
    se = np.abs(sigma(nl.ct_factor + nl.ct_factor_se) - s) if np.isfinite(nl.ct_factor_se) else np.full(v.size, np.nan)
    return nl, GrowthSeries(a.t_s[keep], v, s, se)


DEFAULT_OPTIONS = AnalysisOptions()


def analyze(rec: Recording, tire: Tire, rig: Rig, opt: AnalysisOptions = DEFAULT_OPTIONS) -> Analysis:
    """Every braking event of a recording with the model beside it, the measured growth rate and
    v* from the data and from the model, and the consistency checks.

    Parameters: ``rec``, the aligned recording (``decoders.recording.open_recording``);
    ``tire``, ``rig``, the parameters (``models.load_tire``, ``load_rig``); ``opt``, the events',
    the estimator's and the model's options. Returns the ``Analysis`` (``.summary()`` is the typed
    result); raises a ``ModelError`` when the model cannot be run."""
    events = find_events(rec, for_rig(opt.events, rig))
    notes = [] if events else ["no braking event (no wheel lock while the drum turned)"]
    from .event_workers import analyze_events, worker_count

    todo = []
    for ev in events:
        if ev.i_end - ev.i_rest < 50:
            notes.append(f"event {ev.index} at t = {ev.t_lock_s:.3f} s is too short to analyze")
            continue
        todo.append(ev)
    workers = worker_count(rec, len(todo), opt.event_workers)
    if workers:
        out = analyze_events(_one_event, tire, rig, rec, todo, opt, workers=workers)
    else:
        out = [_one_event(tire, rig, rec.frame, ev, opt) for ev in todo]
    lost = {r: n for r, n in rec.dropped.items() if n}
    if lost:
        notes.append("dropped samples (single lost frames): "
                     + ", ".join(f"{r} {n}" for r, n in lost.items()))
    for role, spans in rec.gaps.items():
        notes.append(f"{role}: {len(spans)} gap(s), first at t = {spans[0][0]:.3f}-{spans[0][1]:.3f} s (left empty)")
    return Analysis(rec, tire, rig, out, notes, list(rec.notes), run_checks(rec, tire, rig, out))
