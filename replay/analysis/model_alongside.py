"""The model run beside a measured event.

- Prediction: the 5-state model (3-state on a rigid rig) from the state at lock estimated
  from the first ``seed_window_s`` of the measured ring and hub speed (and the twist when a
  channel map gives it; lock_state.py: least squares on the linearised response, refined
  with the nonlinear model) — with the drum *driven* by the measured drum speed and load
  (``drum="driven"``, low-passed), so errors in the road-load model do not leak into the ring
  prediction.
- sigma_model(t) = sigma(v_drum(t), F_z(t)): the frozen-speed growth rate at the measured
  speed and load, and its frequency.
- v*_model: the Hopf speed at the event's mean load, with the range it spans over the load's
  2-sigma band as its interval, widened (in quadrature) by +- 1.96 sd from the tire file's fitted
  parameter covariance when it has one (models/uncertainty.py).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...models import Drive, Rig, Tire, crossings, pack
from ...models import kernel as k
from ...models.identify import DrumEvent, initial_speed
from ...models.simulate import simulate
from ...models.stability import growth_rate_packed, mode_frequencies_packed
from ...models.uncertainty import v_star_sd_from_parameters
from .lock_state import LockState, estimate_lock_state
from .sensor import SensorResponse

SEED_CHANNELS = ("ring_speed_radps", "wheel_speed_radps", "ring_twist_rad")  # used when the frame has them


@dataclass(frozen=True)
class ModelOptions:
    """How the model is run beside an event: the fit of the state at lock, the drive's low-pass,
    sigma_model's sampling rate and which model (3 or 5 states)."""
    seed_window_s: float = 0.25  # the state at lock is fitted to the speeds over this long after lock
    seed_refine: bool = True  # refine the linear estimate with the nonlinear model over that window
    seed_rtol: float = 1e-4  # the integrator's relative tolerance in that refinement
    drive_cutoff_fraction: float = 0.25  # measured drum speed and load low-passed at this x the lowest mode
    sigma_rate_hz: float = 100.0  # sigma_model sampled at this rate
    model: int | None = None  # None: the rig's suspension decides (rigid -> 3, compliant -> 5)


@dataclass(frozen=True)
class ModelRun:
    """The model run beside one event (``run_alongside``): its ring speed as the ring sensor shows it,
    the solver's status, sigma_model and the mode frequency over the event, v* with its interval,
    and what a rerun needs (state at start, drive, model)."""
    t_s: np.ndarray
    ring_speed_radps: np.ndarray  # predicted, NaN after the solver stopped
    status: str
    sigma_t_s: np.ndarray
    sigma_per_s: np.ndarray
    frequency_hz: np.ndarray
    v_star_mps: float | None
    v_star_ci_mps: tuple[float, float] | None
    normal_load_n: float
    frequency_at_lock_hz: float
    v_star_sd_from_parameters_mps: float | None = None  # from the tire file's fitted covariance
    y0: np.ndarray | None = None  # the state at the run's start (lock_state's estimate)
    drive: Drive | None = None  # the measured drum speed and load that drove it (time 0 = the run's start)
    model: int | None = None  # the model it ran (None: the rig's suspension decided)
    ring_sensor: SensorResponse = SensorResponse()  # the ring sensor's response the prediction went through


def rerun(tire: Tire, rig: Rig, run: ModelRun) -> np.ndarray:
    """The same run (state at its start, drive, load, model) with another tire: its ring speed
    on ``run.t_s``, as the ring sensor shows it. The nonlinear estimate (nonlinear.py) fits a tire
    this way."""
    res = simulate(tire, rig, y0=run.y0, t_end_s=float(run.t_s[-1] - run.t_s[0]), t_eval_s=run.t_s - run.t_s[0],
                   model=run.model, drum="driven", drive=run.drive, normal_load_n=run.normal_load_n)
    return run.ring_sensor.apply(run.t_s - run.t_s[0], res.ring_speed_radps)


def sigma_model(tire: Tire, rig: Rig, v_mps: np.ndarray, fz_n: np.ndarray, *, model=None):
    """The model's growth rate (1/s) and mode frequency (Hz) at each (speed, load) pair;
    NaN where either is not a positive finite number."""
    p, tab = pack(tire, rig, model=model)
    sig = np.full(v_mps.size, np.nan)
    freq = np.full(v_mps.size, np.nan)
    for i, (v, fz) in enumerate(zip(v_mps, fz_n, strict=True)):
        if not (np.isfinite(v) and np.isfinite(fz) and v > 0 and fz > 0):
            continue
        p[k.FZ] = fz
        g = growth_rate_packed(float(v), p, tab)
        sig[i], freq[i] = g.sigma_per_s[0], g.frequency_hz[0]
    return sig, freq


def v_star_model(tire: Tire, rig: Rig, fz_n: np.ndarray, *, model=None):
    """v* at the mean load; its interval spans the v* over the load's 2-sigma band and, when the
    tire file carries a fitted covariance, +- 1.96 sd from the parameters, combined in quadrature
    on each side. Returns (v*, interval, mean load, sd from the parameters or None)."""
    fz = fz_n[np.isfinite(fz_n)]
    mean = float(np.mean(fz))
    sd = float(np.std(fz))
    at = {}
    for load in (mean, mean - 2 * sd, mean + 2 * sd):
        at[load] = crossings(tire, rig, model=model, normal_load_n=load).v_star_mps if load > 0 else None
    v = at[mean]
    others = [x for x in at.values() if x is not None]
    ci = (min(others), max(others)) if v is not None and others else None
    sd_par = v_star_sd_from_parameters(tire, rig, v, model=model, normal_load_n=mean)
    if ci is not None and sd_par is not None and np.isfinite(sd_par):
        half = 1.96 * sd_par
        ci = (v - float(np.hypot(v - ci[0], half)), v + float(np.hypot(ci[1] - v, half)))
    return v, ci, mean, sd_par


def lowest_mode_hz(tire: Tire, rig: Rig, v_mps: float, fz_n: float, *, model=None) -> float:
    """The lowest oscillatory mode's frequency [Hz] of the locked model at (v, F_z)."""
    p, tab = pack(tire, rig, model=model, normal_load_n=fz_n)
    f = np.asarray(mode_frequencies_packed(float(v_mps), p, tab), float).ravel()
    f = f[np.isfinite(f) & (f > 0)]
    return float(f.min()) if f.size else 10.0


def low_pass(t: np.ndarray, x: np.ndarray, cutoff_hz: float) -> np.ndarray:
    """Zero-phase 2nd-order Butterworth low-pass (scipy's sosfiltfilt) on roughly uniform samples."""
    from scipy.signal import butter, sosfiltfilt

    dt = float(np.median(np.diff(t)))
    nyq = 0.5 / dt
    if not (0 < cutoff_hz < nyq) or x.size < 16:
        return x
    sos = butter(2, cutoff_hz / nyq, output="sos")
    return sosfiltfilt(sos, x, padlen=min(x.size - 1, int(3 / (cutoff_hz * dt))))


def seed_state(tire: Tire, rig: Rig, frame, i_lock: int, v_lock_mps: float, fz_n: float,
               opt: ModelOptions, drive: Drive | None = None) -> LockState:
    """The state at lock from the first ``seed_window_s`` of the mapped speeds (and the twist,
    when mapped): see lock_state.py. ``drive`` is the alongside run's (None: drum frozen)."""
    p, tab = pack(tire, rig, model=opt.model, normal_load_n=fz_n)
    t = frame["t_s"].to_numpy()
    measured = {c: frame[c].to_numpy() for c in SEED_CHANNELS if c in frame.columns}

    def window(y0, tau):  # the alongside model itself (same drive) over the seed window; a looser
        # tolerance than the prediction's (1e-6): the fit's residuals are noise-sized, the
        # integrator's error at 1e-4 is far below them
        return simulate(tire, rig, y0=y0, t_end_s=float(tau[-1]), t_eval_s=tau, model=opt.model,
                        drum="driven" if drive is not None else "frozen", drive=drive, normal_load_n=fz_n,
                        rtol=opt.seed_rtol).y

    return estimate_lock_state(p, tab, t_s=t, measured=measured, t_lock_s=float(t[i_lock]),
                               v_lock_mps=v_lock_mps, window_s=opt.seed_window_s,
                               simulate_window=window if opt.seed_refine else None)


@dataclass(frozen=True)
class EventDrive:
    """What drives the model through one event: the measured drum speed and load (low-passed),
    the speed at lock, the mean load; and the state at lock estimated from the speeds."""
    drive: Drive
    v_lock_mps: float
    normal_load_n: float
    seed: LockState


def _event_arrays(frame, i_lock: int, i_end: int):
    """(log time, drum speed, load) of the event, lock to end."""
    ev = slice(i_lock, i_end)
    return (frame["t_s"].to_numpy()[ev], frame["dyno_speed_mps"].to_numpy()[ev],
            frame["normal_load_n"].to_numpy()[ev])


def event_drive(tire: Tire, rig: Rig, frame, i_lock: int, i_end: int, opt: ModelOptions = ModelOptions()) -> EventDrive:
    """What drives the model over an event: the measured drum speed and load from the lock on,
    low-passed below the model's lowest mode, and the seed state (``EventDrive``)."""
    te, v, fz = _event_arrays(frame, i_lock, i_end)
    ok = np.isfinite(v) & np.isfinite(fz)
    fz_mean = float(np.nanmean(fz))
    # the drive: measured speed and load from the lock on (clamped >= 0: the drum does not reverse),
    # low-passed well below the model's lowest oscillatory mode: the sensors' noise is not a load
    # on the tire. Fed through, the load cell's ~12 N of noise near the mode's frequency drives
    # the ring resonantly (on a tire near v* it dephased the prediction completely); the drum and
    # the load change slowly next to the torsional mode.
    v_max = float(np.nanmax(v[ok])) if ok.any() else 1.0
    cut = opt.drive_cutoff_fraction * lowest_mode_hz(tire, rig, v_max, fz_mean, model=opt.model)
    drive = Drive(te[ok] - te[0], np.maximum(low_pass(te[ok], v[ok], cut), 0.0), low_pass(te[ok], fz[ok], cut))
    v_lock = initial_speed(DrumEvent(te[ok], v[ok], fz[ok])) if ok.sum() > 3 else float(v[0])
    return EventDrive(drive, float(v_lock), fz_mean, seed_state(tire, rig, frame, i_lock, v_lock, fz_mean, opt, drive))


def run_alongside(tire: Tire, rig: Rig, frame, i_lock: int, i_end: int, opt: ModelOptions = ModelOptions()) -> ModelRun:
    """The model run beside the event: driven by the measured drum speed and load from rows
    ``i_lock`` to ``i_end`` of ``frame``, seeded with the state at rest; returns a ``ModelRun`` (times,
    the model's ring speed, its growth rate and mode frequency over the event, the model's v*)."""
    te, v, fz = _event_arrays(frame, i_lock, i_end)
    ed = event_drive(tire, rig, frame, i_lock, i_end, opt)
    drive, fz_mean, y0 = ed.drive, ed.normal_load_n, ed.seed.y0
    dur = float(te[-1] - te[0])
    res = simulate(tire, rig, y0=y0, t_end_s=dur, t_eval_s=te - te[0], model=opt.model, drum="driven",
                   drive=drive, normal_load_n=fz_mean)
    step = max(1, int(round(1.0 / (opt.sigma_rate_hz * np.median(np.diff(te))))))
    ts = te[::step]
    sig, freq = sigma_model(tire, rig, v[::step], fz[::step], model=opt.model)
    vs, ci, load, vs_sd = v_star_model(tire, rig, fz, model=opt.model)
    f_lock = float(freq[np.isfinite(freq)][0]) if np.isfinite(freq).any() else float("nan")
    # the prediction as the ring sensor shows it (its latency and low-pass, fitted with the seed)
    ring = ed.seed.ring_sensor.apply(te - te[0], res.ring_speed_radps)
    return ModelRun(te, ring, res.message, ts, sig, freq, vs, ci, load, f_lock, vs_sd, y0, drive, opt.model,
                    ed.seed.ring_sensor)
