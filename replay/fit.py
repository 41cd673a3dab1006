"""Identification from rig logs (the paper's section 4): logs -> events -> friction and damping
fits (``models.identify``) -> a fitted tire file the other commands accept, with a companion
JSON of uncertainties and residuals, and optionally an .rrd of the fits over the data."""
from __future__ import annotations

import tomllib
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..decoders.recording import Recording, open_recording
from ..models import Rig, Tire
from ..models.identify import DampingFit, DrumEvent, FrictionFit, drum_speed_model, fit_damping, fit_friction

from .analysis.analyze import analyze
from .errors import ReplayError

# the free oscillation used for C_T: from just after the lock shock, for this long
DAMPING_FROM_S = 0.03
DAMPING_SPAN_S = 0.37
V_MIN_MPS = 0.3  # the friction fit stops here (near rest g' is unbounded)


@dataclass(frozen=True)
class EventData:
    log: str
    index: int
    recording: Recording
    i_lock: int
    i_end: int
    v_star_mps: float | None


@dataclass(frozen=True)
class FitResult:
    friction: FrictionFit
    damping: list[tuple[EventData, DampingFit]]
    ct_nms_per_rad: float
    ct_se_nms_per_rad: float
    ct_spread_nms_per_rad: float
    skipped: list[str]  # events whose damping could not be fitted, and why
    events: list[EventData]


def collect_events(logs: list[Path], tire: Tire, rig: Rig, *, dbc=None, channels=None) -> list[EventData]:
    out, empty = [], []
    for log in logs:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            rec = open_recording(log, dbc=dbc, channels=channels)
        a = analyze(rec, tire, rig)
        if not a.events:
            empty.append(f"{log}: no braking event")
        for ea in a.events:
            if ea.event.t_stop_s is None:
                empty.append(f"{log} (event {ea.event.index}: the log ends before the drum stops)")
                continue
            out.append(EventData(str(log), ea.event.index, rec, ea.event.i_lock, ea.event.i_end, ea.model.v_star_mps))
    if not out:
        raise ReplayError(", ".join(map(str, logs)), "no complete braking event (lock to drum stop) to fit ("
                          + "; ".join(empty) + ")")
    return out


def _arrays(ev: EventData):
    f = ev.recording.frame
    sl = slice(ev.i_lock, ev.i_end)
    return (f["t_s"].to_numpy()[sl], f["dyno_speed_mps"].to_numpy()[sl], f["normal_load_n"].to_numpy()[sl],
            f["ring_twist_rad"].to_numpy()[sl] if "ring_twist_rad" in f.columns else None)


def damping_segment(ev: EventData):
    t, v, fz, tw = _arrays(ev)
    m = (t >= t[0] + DAMPING_FROM_S) & (t < t[0] + DAMPING_FROM_S + DAMPING_SPAN_S)
    return t[m], tw[m] if tw is not None else None, v[m], fz[m]


def fit_logs(logs: list[Path], tire: Tire, rig: Rig, *, dbc=None, channels=None) -> FitResult:
    events = collect_events(logs, tire, rig, dbc=dbc, channels=channels)
    drum = []
    for ev in events:
        t, v, fz, _ = _arrays(ev)
        drum.append(DrumEvent(t, v, fz))
    try:
        friction = fit_friction(drum, tire, rig, v_min_mps=V_MIN_MPS)
    except ValueError as exc:
        raise ReplayError(events[0].log, f"friction cannot be fitted: {exc}") from None
    # damping with the fitted friction (the decay depends on the friction slope too)
    from dataclasses import replace

    tire_mu = replace(tire, mu_s=friction.mu_s, mu_c=friction.mu_c)
    fits, skipped = [], []
    for ev in events:
        t, tw, v, fz = damping_segment(ev)
        if tw is None:
            skipped.append(f"{ev.log} event {ev.index}: no ring_twist_rad channel (map the sidewall twist)")
            continue
        if ev.v_star_mps is not None and np.nanmin(v) <= ev.v_star_mps:
            skipped.append(f"{ev.log} event {ev.index}: the drum is already below v* = {ev.v_star_mps:.2f} m/s "
                           f"after the lock: no decaying part")
            continue
        try:
            fits.append((ev, fit_damping(t, tw, v, fz, tire_mu, rig)))
        except ValueError as exc:
            skipped.append(f"{ev.log} event {ev.index}: {exc}")
    if not fits:
        raise ReplayError(events[0].log, "no usable decaying oscillation to fit C_T: " + "; ".join(skipped))
    ct = np.array([f.ct_nms_per_rad for _, f in fits])
    se = np.array([f.ct_se_nms_per_rad for _, f in fits])
    w = 1 / np.where(np.isfinite(se) & (se > 0), se, np.nanmax(se[np.isfinite(se)], initial=1.0)) ** 2
    ct_mean = float(np.sum(w * ct) / np.sum(w))
    ct_se = float(1 / np.sqrt(np.sum(w)))
    spread = float(ct.std(ddof=1)) if ct.size > 1 else 0.0
    return FitResult(friction, fits, ct_mean, ct_se, spread, skipped, events)


def fitted_tire_toml(source: Path, res: FitResult, logs: list[Path]) -> str:
    import tomli_w

    doc = tomllib.loads(source.read_text())
    doc["name"] = f"{doc.get('name', 'tire')}-fitted"
    doc["mu_s"] = round(res.friction.mu_s, 6)
    doc["mu_c"] = round(res.friction.mu_c, 6)
    doc["ct_nms_per_rad"] = round(res.ct_nms_per_rad, 6)
    f = res.friction
    head = [
        f"# Fitted by `rigreplay fit` from {len(logs)} log(s), {f.n_tests} braking event(s); other values from {source}.",
        f"# mu_s = {f.mu_s:.4f} +- {f.mu_s_sd:.4f}, mu_c = {f.mu_c:.4f} +- {f.mu_c_sd:.4f} "
        f"({'spread over the tests' if f.n_tests > 1 else 'standard error'}); v_s and alpha held fixed; "
        f"drum-speed residual rms {f.residual_rms_mps:.4f} m/s.",
        f"# ct_nms_per_rad = {res.ct_nms_per_rad:.4f} +- {res.ct_se_nms_per_rad:.4f} (spread over events "
        f"{res.ct_spread_nms_per_rad:.4f}); stiffness as given. Details: the companion .fit.json.",
    ]
    return "\n".join(head) + "\n" + tomli_w.dumps(doc)


def fit_json(res: FitResult, logs: list[Path], tire_file: Path) -> dict:
    f = res.friction
    return {
        "logs": [str(x) for x in logs], "tire_file": str(tire_file),
        "mu_s": f.mu_s, "mu_s_sd": f.mu_s_sd, "mu_c": f.mu_c, "mu_c_sd": f.mu_c_sd,
        "mu_per_test": [{"mu_s": a, "mu_c": b} for a, b in f.per_test],
        "drum_residual_rms_mps": f.residual_rms_mps,
        "ct_nms_per_rad": res.ct_nms_per_rad, "ct_se_nms_per_rad": res.ct_se_nms_per_rad,
        "ct_spread_nms_per_rad": res.ct_spread_nms_per_rad,
        "ct_per_event": [{"log": ev.log, "event": ev.index, "ct_nms_per_rad": d.ct_nms_per_rad,
                          "ct_se_nms_per_rad": d.ct_se_nms_per_rad, "t_from_s": d.t_from_s, "t_to_s": d.t_to_s,
                          "twist_residual_rms_rad": d.residual_rms_rad,
                          "modes": [{"sigma_per_s": m.sigma_per_s, "sigma_se_per_s": m.sigma_se_per_s,
                                     "frequency_hz": m.frequency_hz, "amplitude_rad": m.amplitude,
                                     "phase_rad": m.phase_rad} for m in d.modes]}
                         for ev, d in res.damping],
        "skipped": res.skipped,
    }


@dataclass(frozen=True)
class FitCurve:
    """One measured quantity of one event beside what the fit makes of it (for the fit's view)."""
    entity: str  # e.g. /fit/event_0/drum_speed_mps
    label: str
    quantity: str  # "drum_speed_mps" or "ring_twist_rad"
    recording: object  # the event's Recording (for its timelines)
    t_s: np.ndarray
    measured: np.ndarray
    fitted: np.ndarray


def fit_curves(res: FitResult, tire: Tire, rig: Rig) -> list[FitCurve]:
    """Measured vs fitted drum speed per event, and the sidewall twist after lock with the fitted
    damped response over it (``tire`` carries the fitted friction)."""
    out = []
    for i, ev in enumerate(res.events):
        t, v, fz, _ = _arrays(ev)
        vm = drum_speed_model(DrumEvent(t, v, fz), res.friction.mu_s, res.friction.mu_c, tire, rig, v_min_mps=V_MIN_MPS)
        out.append(FitCurve(f"/fit/event_{i}/drum_speed_mps", f"{Path(ev.log).name} #{ev.index}: drum speed [m/s]",
                            "drum_speed_mps", ev.recording, t, v, vm))
    for ev, d in res.damping:
        t, tw, _, _ = damping_segment(ev)
        out.append(FitCurve(f"/fit/event_{res.events.index(ev)}/ring_twist_rad",
                            f"{Path(ev.log).name} #{ev.index}: sidewall twist [rad]", "ring_twist_rad", ev.recording,
                            t, tw, d.response(t)))
    return out
