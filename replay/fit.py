"""Identification from rig logs (the paper's section 4): logs -> events -> what the mapped
channels allow -> a fitted tire file the other commands accept (with the fitted parameters'
covariance in its ``[uncertainty]`` table) and a companion JSON saying, for every parameter,
whether it was fitted, held fixed, or could not be identified, and why.

- friction (``mu_s``, ``mu_c``; ``vs``, ``alpha`` on request): from the drum's deceleration,
  per event (models.identify.fit_friction_event: drum speed, load, drum mass, and the measured
  ring speed for the slip);
- torsion (``ct``, ``kt``): from the oscillation after lock in the measured ring and hub speed
  (analysis/torsion_fit.py), per event, with the fitted friction;
- uncertainty: per parameter, the events' inverse-variance mean; its standard error scaled by
  the Birge ratio (the scatter between events beyond their own errors, which is model error
  the single fits cannot see) and, in quadrature, a relative model-error floor calibrated on
  the simulated matrix of bench/bench_fit.py (``MODEL_ERROR``). The 95 % interval is ±1.96 sd.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..decoders.recording import Recording
from ..models import Rig, Tire
from ..models.errors import IdentificationError
from ..models.identify import FRICTION_PARAMETERS, DrumEvent, FrictionEventFit, fit_friction_event
from ..models.uncertainty import ct_friction_gradient
from .analysis.events import EventOptions, find_events, for_rig
from .analysis.model_alongside import ModelOptions, event_drive
from .analysis.sensor import SensorResponse
from .analysis.torsion_fit import TORSION_PARAMETERS, TorsionFit, fit_torsion, with_torsion
from .errors import ReplayError
from .logs import LogOptions, open_log

V_MIN_MPS = 0.3  # the friction fit stops here (near rest g' is unbounded)
TORSION_WINDOW_S = 0.4  # the torsion fit's span after lock

PARAMETERS = FRICTION_PARAMETERS + TORSION_PARAMETERS
DEFAULT_FREE = ("mu_s", "mu_c", "ct", "kt")
# --free name -> (the tire file's key, unit)
TIRE_KEYS = {"mu_s": ("mu_s", ""), "mu_c": ("mu_c", ""), "vs": ("vs_mps", "m/s"), "alpha": ("alpha", ""),
             "ct": ("ct_nms_per_rad", "N m s/rad"), "kt": ("kt_factor", "")}
# relative model-error floor [1] added in quadrature to each parameter's standard error; calibrated
# on bench/bench_fit.py (the smallest values that give >= 90 % coverage there, rounded up)
# (mu: mostly the load cell's zero drift, ~0.3 % of F_z by the lock, which no drum fit can tell
# from friction)
MODEL_ERROR = {"mu_s": 0.006, "mu_c": 0.006, "vs": 0.05, "alpha": 0.05, "ct": 0.04, "kt": 0.01}
# a parameter whose relative standard error exceeds this is reported as not identifiable
IDENTIFIABLE_REL_SD = 0.3


@dataclass(frozen=True)
class EventData:
    """One event a fit uses: its log and index, the recording, its sample indices (lock, rest, end)
    and the ring sensor's response."""
    log: str
    index: int
    recording: Recording
    i_rest: int  # the hub at rest: the locked phase starts (events.py): the torsion fit's start
    i_end: int
    i_lock: int  # the hub below the lock speed: the drum's deceleration is the sliding tire's from here
    ring_sensor: SensorResponse = SensorResponse()  # the ring sensor's lag, undone for the friction's slip


@dataclass(frozen=True)
class Parameter:
    """What the fit made of one parameter: ``fitted``, ``fixed`` or ``not_identifiable``, its value
    and 1-sigma ``sd``, why, and the value per event."""
    name: str
    state: str  # "fitted", "fixed" or "not_identifiable"
    value: float
    sd: float | None = None
    reason: str = ""
    per_event: tuple[float, ...] = ()

    @property
    def ci95(self) -> tuple[float, float] | None:
        """The 95 % interval, value +- 1.96 sd, or None without an sd."""
        return None if self.sd is None else (self.value - 1.96 * self.sd, self.value + 1.96 * self.sd)


@dataclass(frozen=True)
class FitResult:
    """A fit: each parameter's state, the fitted tire, the covariance of the fitted values, the
    per-event fits, K_T at lock (N m/rad), the drum's rms residual (m/s) and what was skipped."""
    parameters: dict[str, Parameter]
    tire: Tire  # the starting tire with the fitted values
    covariance_names: tuple[str, ...]
    covariance: np.ndarray
    friction: list[tuple[EventData, FrictionEventFit]]
    torsion: list[tuple[EventData, TorsionFit]]
    kt_at_lock_nm_per_rad: float | None  # the fitted tire's tangent K_T at the (first) lock
    kt_at_lock_sd_nm_per_rad: float | None
    drum_residual_rms_mps: float
    skipped: list[str]
    events: list[EventData]


def parse_free(text: str) -> tuple[str, ...]:
    """The parameter names of ``--free`` (comma separated); ``ArgumentError`` for none or an unknown one."""
    names = tuple(x.strip() for x in text.split(",") if x.strip())
    bad = [x for x in names if x not in PARAMETERS]
    if bad or not names:
        from ..models.errors import ArgumentError

        raise ArgumentError("--free", f"unknown parameter(s) {', '.join(bad) or '(none given)'}; "
                                      f"choose from {', '.join(PARAMETERS)}")
    return names


def collect_events(logs: list[Path], tire: Tire, rig: Rig, *, dbc=None, channels=None,
                   notes: list[str] | None = None) -> list[EventData]:
    """The complete braking events (lock to drum stop) of the logs; what reading them noticed
    goes to ``notes``."""
    notes = [] if notes is None else notes
    out, empty = [], []
    for log in logs:
        rec = open_log(log, LogOptions(dbc=dbc, channels=channels)).recording()
        notes.extend(f"{n}" for n in rec.notes)  # a damaged log is reported here too
        events = find_events(rec, for_rig(EventOptions(), rig))
        if not events:
            empty.append(f"{log}: no braking event")
        for ev in events:
            if ev.t_stop_s is None:
                empty.append(f"{log} (event {ev.index}: the log ends before the drum stops)")
                continue
            out.append(EventData(str(log), ev.index, rec, ev.i_rest, ev.i_end, ev.i_lock))
    if not out:
        raise ReplayError(", ".join(map(str, logs)), "no complete braking event (lock to drum stop) to fit ("
                          + "; ".join(empty) + ")")
    return out


def _column(ev: EventData, name: str, start: int) -> np.ndarray | None:
    f = ev.recording.frame
    return f[name].to_numpy()[start:ev.i_end] if name in f.columns else None


def drum_event(ev: EventData) -> DrumEvent:
    """The drum's deceleration from the lock on (the tire slides from there, the measured ring
    speed giving its slip), not only from the hub's rest: the approach's speeds are data too."""
    t, v, fz, ring = (_column(ev, c, ev.i_lock) for c in ("t_s", "dyno_speed_mps", "normal_load_n", "ring_speed_radps"))
    return DrumEvent(t, v, fz, None if ring is None else ev.ring_sensor.undo(t, ring))


def combine(name: str, values: np.ndarray, ses: np.ndarray) -> tuple[float, float]:
    """Inverse-variance mean over events and its honest standard deviation (module doc)."""
    ok = np.isfinite(values) & np.isfinite(ses) & (ses > 0)
    if not ok.any():
        return float(np.nanmean(values)), float("nan")
    x, s = values[ok], ses[ok]
    w = 1 / s ** 2
    mean = float(np.sum(w * x) / np.sum(w))
    se = float(1 / np.sqrt(np.sum(w)))
    if x.size > 1:
        birge = math.sqrt(float(np.sum(w * (x - mean) ** 2)) / (x.size - 1))
        se *= max(1.0, birge)
    return mean, math.hypot(se, MODEL_ERROR[name] * abs(mean))


def _fit_friction(events, tire, rig, free, notes):
    """Per-event friction fits with the free friction parameters; a parameter the data do not
    constrain (relative sd > IDENTIFIABLE_REL_SD, or a fit on a bound) is dropped and the rest refitted."""
    want = tuple(x for x in FRICTION_PARAMETERS if x in free)
    status: dict[str, Parameter] = {}
    while want:
        fits, failed = [], []
        for ev in events:
            try:
                fits.append((ev, fit_friction_event(drum_event(ev), tire, rig, free=want, v_min_mps=V_MIN_MPS)))
            except IdentificationError as exc:
                failed.append(f"{ev.log} event {ev.index}: {exc}")
        if not fits:
            reason = "; ".join(failed)
            for x in want:
                status[x] = Parameter(x, "not_identifiable", getattr(tire, TIRE_KEYS[x][0]), reason=reason)
            return [], status
        vals = {x: np.array([f.values[x] for _, f in fits]) for x in want}
        ses = {x: np.array([f.se(x) for _, f in fits]) for x in want}
        combined = {x: combine(x, vals[x], ses[x]) for x in want}
        weak = [x for x in want if x in ("vs", "alpha")
                and not (combined[x][1] <= IDENTIFIABLE_REL_SD * abs(combined[x][0]))]
        if weak:
            for x in weak:
                status[x] = Parameter(x, "not_identifiable", getattr(tire, TIRE_KEYS[x][0]),
                                      reason=f"the drum's deceleration does not constrain it (fitted "
                                             f"{combined[x][0]:.3g} +- {combined[x][1]:.2g}); held at the tire file's value")
            want = tuple(x for x in want if x not in weak)
            continue
        for x in want:
            status[x] = Parameter(x, "fitted", combined[x][0], combined[x][1], per_event=tuple(map(float, vals[x])))
        notes.extend(failed)
        return fits, status
    return [], status


def _fit_torsion(events, tire, rig, free, notes, *, kt_starts: tuple[float, ...] | None = None):
    want = tuple(x for x in TORSION_PARAMETERS if x in free)
    if not want:
        return [], {}
    opt = ModelOptions(seed_refine=False)  # the torsion fit refines the state at lock itself
    fits = []
    for ev in events:
        f = ev.recording.frame
        try:
            ed = event_drive(tire, rig, f, ev.i_rest, ev.i_end, opt)
            measured = {c: f[c].to_numpy() for c in ("ring_speed_radps", "wheel_speed_radps", "ring_twist_rad")
                        if c in f.columns}
            fits.append((ev, fit_torsion(tire, rig, t_s=f["t_s"].to_numpy(), measured=measured,
                                         t_lock_s=float(f["t_s"][ev.i_rest]), v_lock_mps=ed.v_lock_mps,
                                         normal_load_n=ed.normal_load_n, drive=ed.drive, y0_guess=ed.seed.y0,
                                         free=want, window_s=TORSION_WINDOW_S, model=opt.model,
                                         **({} if kt_starts is None else {"kt_starts": kt_starts}))))
        except IdentificationError as exc:
            notes.append(f"{ev.log} event {ev.index}: {exc}")
    status = {}
    for x in want:
        if not fits:
            status[x] = Parameter(x, "not_identifiable", 1.0 if x == "kt" else tire.ct_nms_per_rad,
                                  reason="no event's oscillation after lock could be fitted")
            continue
        vals = np.array([t.ct_nms_per_rad if x == "ct" else t.kt_factor for _, t in fits])
        ses = np.array([t.ct_se_nms_per_rad if x == "ct" else t.kt_factor_se for _, t in fits])
        mean, sd = combine(x, vals, ses)
        if not (sd <= IDENTIFIABLE_REL_SD * abs(mean)):
            status[x] = Parameter(x, "not_identifiable", 1.0 if x == "kt" else tire.ct_nms_per_rad,
                                  reason=f"the oscillation after lock is too small or too short to constrain it "
                                         f"(fitted {mean:.3g} +- {sd:.2g}); held at the tire file's value")
        else:
            status[x] = Parameter(x, "fitted", mean, sd, per_event=tuple(map(float, vals)))
    return fits, status


def fit_logs(logs: list[Path], tire: Tire, rig: Rig, *, dbc=None, channels=None,
             free: tuple[str, ...] = DEFAULT_FREE) -> FitResult:
    """Friction and torsion parameters from the complete braking events of ``logs``
    (docs/identification.md), starting from ``tire`` on ``rig``; ``free`` names what to fit
    (``PARAMETERS``), the rest is held at the tire file's values.

    Returns the ``FitResult`` (each parameter fitted, fixed or not identifiable with the reason;
    the fitted tire; the covariance); raises ``ReplayError`` when no event can be fitted."""
    read: list[str] = []
    events = collect_events(logs, tire, rig, dbc=dbc, channels=channels, notes=read)
    notes, friction, status, fitted, torsion, st = _friction_then_torsion(events, tire, rig, free)
    # the friction's slip comes from the measured ring speed: when the torsion fit finds that the
    # ring sensor lags (latency, low-pass), both are fitted again with the ring's lag undone
    lagging = {id(ev): tf.ring_sensor for ev, tf in torsion if tf.ring_sensor.delay_s + tf.ring_sensor.lag_s > 5e-4}
    if lagging:
        events = [dataclasses.replace(ev, ring_sensor=lagging.get(id(ev), SensorResponse())) for ev in events]
        notes, friction, status, fitted, torsion, st = _friction_then_torsion(events, tire, rig, free)
    notes = read + notes
    status.update(st)
    if "ct" in st and st["ct"].state == "fitted":
        fitted = with_torsion(fitted, ct=st["ct"].value)
    if "kt" in st and st["kt"].state == "fitted":
        fitted = with_torsion(fitted, kt_factor=st["kt"].value)
    for x in PARAMETERS:
        if x not in status:
            value = 1.0 if x == "kt" else getattr(tire, TIRE_KEYS[x][0])
            status[x] = Parameter(x, "fixed", value, reason="not in --free: the tire file's value")
    if not any(p.state == "fitted" for p in status.values()):
        raise ReplayError(events[0].log, "nothing could be fitted: " + "; ".join(
            f"{p.name}: {p.reason}" for p in status.values() if p.state == "not_identifiable"))
    names = tuple(x for x in PARAMETERS if status[x].state == "fitted")
    cov = np.diag([status[x].sd ** 2 for x in names])
    # the correlations the per-event fits see (mu_s with mu_c; C_T with K_T), at the combined sds
    for group, source in ((FRICTION_PARAMETERS, friction), (TORSION_PARAMETERS, torsion)):
        idx = [names.index(x) for x in group if x in names]
        if len(idx) == 2 and source:
            r = _mean_correlation(group, names, source)
            i, j = idx
            cov[i, j] = cov[j, i] = r * status[names[i]].sd * status[names[j]].sd
    if torsion and "ct" in names:
        cov = _with_friction_in_ct(cov, names, fitted, rig, torsion)
        status["ct"] = dataclasses.replace(status["ct"], sd=float(np.sqrt(cov[names.index("ct"), names.index("ct")])))
    kt_lock = kt_sd = None
    if torsion:
        tf = torsion[0][1]
        kt_lock = tf.kt_at_lock_nm_per_rad * (status["kt"].value / tf.kt_factor if status["kt"].state == "fitted" else 1)
        kt_sd = kt_lock * status["kt"].sd / status["kt"].value if status["kt"].state == "fitted" else None
    rms = float(np.sqrt(np.mean([f.residual_rms_mps ** 2 for _, f in friction]))) if friction else float("nan")
    return FitResult(status, fitted, names, cov, friction, torsion, kt_lock, kt_sd, rms, notes, events)


def _with_friction_in_ct(cov: np.ndarray, names: tuple[str, ...], tire: Tire, rig: Rig, torsion) -> np.ndarray:
    """The fitted C_T's covariance with the friction parameters it was fitted under: var(C_T) +=
    g' S g and cov(C_T, friction) = S g, with g = ct_friction_gradient and S the friction block."""
    fr = [x for x in FRICTION_PARAMETERS if x in names]
    if not fr:
        return cov
    ev, tf = torsion[0]
    f = ev.recording.frame
    v_lock = float(f["dyno_speed_mps"][ev.i_rest])
    fz = float(np.nanmean(f["normal_load_n"].to_numpy()[ev.i_rest:ev.i_end]))
    g = ct_friction_gradient(tire, rig, v_lock, fz, tuple(TIRE_KEYS[x][0] for x in fr))
    if not np.all(np.isfinite(g)):
        return cov
    idx = [names.index(x) for x in fr]
    c = names.index("ct")
    s = cov[np.ix_(idx, idx)]
    out = cov.copy()
    out[c, c] += float(g @ s @ g)
    sg = s @ g
    for i, j in enumerate(idx):
        out[c, j] = out[j, c] = out[c, j] + sg[i]
    return out


def _friction_then_torsion(events, tire: Tire, rig: Rig, free):
    """The friction from the drums, then the torsion with the fitted friction (the oscillation's
    decay depends on the friction's slope too): (notes, friction fits, their status, the tire
    with the fitted friction, torsion fits, their status)."""
    notes: list[str] = []
    friction, status = _fit_friction(events, tire, rig, free, notes)
    fitted = tire
    for x, p in status.items():
        if p.state == "fitted":
            fitted = dataclasses.replace(fitted, **{TIRE_KEYS[x][0]: p.value})
    torsion, st = _fit_torsion(events, fitted, rig, free, notes)
    return notes, friction, status, fitted, torsion, st


def _mean_correlation(group, names, fits) -> float:
    rs = []
    for _, f in fits:
        if isinstance(f, TorsionFit):
            rs.append(f.correlation)
        elif all(x in f.free for x in group[:2]):
            c = f.covariance
            i, j = f.free.index(group[0]), f.free.index(group[1])
            rs.append(c[i, j] / math.sqrt(c[i, i] * c[j, j]))
    rs = [r for r in rs if np.isfinite(r)]
    return float(np.clip(np.mean(rs), -0.99, 0.99)) if rs else 0.0
