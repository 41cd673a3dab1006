"""Consistency checks: plausible mistakes that would otherwise give wrong answers without a word.

Each check reads the recording (its channels' sources, units and DBC ranges: ``ChannelInfo``),
the tire and rig files and the events found, and says what looks wrong as a ``Check`` (code,
message, role, evidence with the numbers). They are warnings: the analysis goes on, and every
command prints them (text and ``--json``); ``--strict`` turns any into exit code 4. One registry,
``CHECKS``; a new check is one function and one line.

| code | what |
|---|---|
| unit_contradicts_dbc | the map's unit for a CAN signal is not the DBC's |
| saturated | a role sits at its DBC range's limit (share of samples, time span) |
| rolling_radius | drum speed / wheel speed while rolling freely is not the tire's radius (3 %); a factor of 3.6 or 9.55 names the unit mistake |
| load_far_from_rig | the measured load is more than 25 % off the rig file's normal_load_n |
| ring_rate_low | the ring speed is sampled below 8 x the torsional mode's frequency |
| ring_hub_latency | while rolling, the ring speed lags (or leads) the hub's by more than a sample |
| one_signal_two_roles | two roles read the same signal |
| ring_hub_swapped | after the lock the hub oscillates in the torsional band and the ring does not |
| timestamps_jitter | a channel's stamps are arrival times (bunched): its sample times rebuilt from its rate |
| model_disagrees, model_frequency, model_friction | the data contradict the model (model_checks.py) |
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ...decoders.channels import ROLES, UNITS


@dataclass(frozen=True)
class Check:
    """One warning: its ``code`` (the table above), the ``message`` in words, the ``role`` it concerns
    (None: the log or the files as a whole) and the ``evidence`` with the numbers."""
    code: str
    message: str
    role: str | None = None
    evidence: str = ""


@dataclass(frozen=True)
class CheckOptions:
    """The checks' thresholds, the model's checks' (model_checks.py) included."""
    saturated_share: float = 0.005  # a role with more of its samples at a DBC limit is saturated
    radius_tolerance: float = 0.03  # rolling radius from the log vs the tire file's
    load_tolerance: float = 0.25  # measured load vs the rig file's normal_load_n
    ring_rate_per_mode: float = 8.0  # the ring's sample rate at least this x the mode's frequency
    min_correlation: float = 0.6  # the latency check speaks only where ring and hub share this much variation
    swap_ratio: float = 1.2  # the hub's torsional-band RMS over the ring's after the lock beyond which a swap is asked
    # the model's checks (model_checks.py)
    model_v_star_rel: float = 0.10  # measured v* vs the model's: beyond this share (and outside the interval)
    model_frequency_rel: float = 0.03  # the ring's spectral peak vs the nearest model mode (agree to 0.7 % when right)
    model_friction_rel: float = 0.12  # mu from the drum's deceleration vs the tire file's g(v)
    v_floor_mps: float = 0.6  # the estimator's lowest analyzed speed (oscillation.EstimatorOptions.v_min_mps)
    min_mode_hz: float = 2.0  # spectral peaks below this are the drum's trend, not a mode
    peak_over_floor: float = 30.0  # a spectral peak this many times the band's median is a mode
    friction_v_min_mps: float = 1.0  # below it the stop's own transient
    friction_window_s: float = 0.25  # the drum speed's derivative: a quadratic over this span


# unit factors a mistaken unit leaves between two speeds, and what each suggests
UNIT_FACTORS = {3.6: "km/h read as m/s", 1 / 3.6: "m/s read as km/h", 60 / (2 * np.pi): "rpm read as rad/s",
                2 * np.pi / 60: "rad/s read as rpm"}


def _unit_vs_dbc(ctx) -> list[Check]:
    out = []
    for role, ch in ctx.rec.channels.items():
        if ch.map_unit is None or not ch.dbc_unit or ch.map_unit == ch.dbc_unit:
            continue
        a, b = UNITS.get(ch.map_unit), UNITS.get(ch.dbc_unit)
        if a is not None and b is not None and np.isclose(a[1], b[1]) and a[0] == b[0]:
            continue  # the same unit spelled otherwise (Nm, N.m)
        out.append(Check("unit_contradicts_dbc", f"{role}: the channel map reads {ch.source} in {ch.map_unit!r}, "
                                                 f"but the DBC gives its unit as {ch.dbc_unit!r}", role,
                         f"map unit {ch.map_unit!r}, DBC unit {ch.dbc_unit!r}"))
    return out


def _clipping(ctx, role: str):
    """(lo, hi, step, share, t_s of the clipped samples) where ``role`` sits at its range's limits
    on more than ``saturated_share`` of its samples (its DBC range; without one, a plateau at its
    own extreme); None where it does not."""
    ch = ctx.rec.channels.get(role)
    if ch is None or role not in ctx.rec.series or ROLES[role].quantity == "count":
        return None  # (a count is a state code: its limits are values, not saturation)
    s = ctx.rec.series[role]
    t, v = s["t_s"].to_numpy(), s["value"].to_numpy()
    ok = np.isfinite(v)
    if not ok.any():
        return None
    if ch.limits_si is not None:
        lo, hi, step = ch.limits_si
    else:  # no DBC range (MCAP): a signal flat at its own extreme is clipped somewhere upstream
        lo, hi, step = float(np.min(v[ok])), float(np.max(v[ok])), 0.0
    at = ok & _at(v, lo, hi, step)
    if ch.limits_si is None and (np.unique(v[at]).size > 2 or at.sum() < 20):
        return None  # a few samples at the extremes of a free signal: no plateau
    share = float(at.sum() / max(ok.sum(), 1))
    return (lo, hi, step, share, t[at]) if share > ctx.opt.saturated_share else None


def _at(v: np.ndarray, lo: float, hi: float, step: float) -> np.ndarray:
    with np.errstate(invalid="ignore"):
        return ((v >= hi - 0.5 * step) | (v <= lo + 0.5 * step)) & (np.abs(v) > 0)


def unclipped(ctx, role: str, values: np.ndarray) -> np.ndarray:
    """The samples of ``values`` (``role``'s, on any time base) that are not at the limits the
    saturation check flags: every other check reads only these (a check must not draw a
    conclusion from the samples another check says are wrong)."""
    c = _clipping(ctx, role)
    return np.ones(values.shape, bool) if c is None else ~_at(values, c[0], c[1], c[2])


def _saturation(ctx) -> list[Check]:
    out = []
    for role in ctx.rec.channels:
        c = _clipping(ctx, role)
        if c is None:
            continue
        lo, hi, _, share, ts = c
        out.append(Check("saturated", f"{role}: {100 * share:.1f} % of its samples sit at the DBC range's limit "
                                      f"({lo:.4g} .. {hi:.4g} SI), from t = {ts[0]:.2f} to {ts[-1]:.2f} s: the "
                                      "sensor is saturated there", role,
                         f"share {share:.4f}, t {ts[0]:.3f}-{ts[-1]:.3f} s, limits {lo:.6g}..{hi:.6g}"))
    return out


def _rolling_mask(ctx) -> np.ndarray | None:
    """Rows where the tire rolls freely: before the first brake apply (or lock), drum > 1 m/s,
    the wheel turning, neither speed at a limit the saturation check flags."""
    f = ctx.rec.frame
    if not ctx.events or "wheel_speed_radps" not in f.columns:
        return None
    ev = ctx.events[0].event
    t_end = ev.t_brake_s if ev.t_brake_s is not None else ev.t_lock_s - 0.3
    t, v, w = f["t_s"].to_numpy(), f["dyno_speed_mps"].to_numpy(), f["wheel_speed_radps"].to_numpy()
    m = (t < t_end - 0.05) & np.isfinite(v) & np.isfinite(w) & (v > 1.0) & (np.abs(w) > 1.0)
    m &= unclipped(ctx, "wheel_speed_radps", w) & unclipped(ctx, "dyno_speed_mps", v)
    ch = ctx.rec.channels.get("wheel_speed_radps")
    if ch is not None and ch.limits_si is not None:
        m &= (w < ch.limits_si[1] - ch.limits_si[2]) & (w > ch.limits_si[0] + ch.limits_si[2])
    return m if m.sum() >= 20 else None


def _rolling_radius(ctx) -> list[Check]:
    m = _rolling_mask(ctx)
    if m is None:
        return []
    f = ctx.rec.frame
    v, w = f["dyno_speed_mps"].to_numpy()[m], f["wheel_speed_radps"].to_numpy()[m]
    r_log = float(np.median(v / w))
    r_file = ctx.tire.radius_m
    ratio = r_log / r_file
    if abs(ratio - 1) <= ctx.opt.radius_tolerance:
        return []
    slip = float(np.median(1 - r_file * w / v))
    evidence = (f"drum / wheel speed while rolling freely: {r_log:.4g} m over {int(m.sum())} samples; tire file "
                f"radius_m {r_file:.4g}; slip with it {100 * slip:.1f} %")
    for factor, what in UNIT_FACTORS.items():
        if abs(ratio / factor - 1) < 0.05:
            role = "dyno_speed_mps" if factor in (3.6, 1 / 3.6) else "wheel_speed_radps"
            return [Check("rolling_radius", f"the drum speed is {ratio:.2f} x the wheel's rim speed while rolling "
                                            f"freely: {what}? (check the unit of {role})", role, evidence)]
    return [Check("rolling_radius", f"the log rolls at a radius of {r_log:.3f} m (drum / wheel speed while rolling "
                                    f"freely), the tire file says {r_file:.3f} m ({100 * (ratio - 1):+.1f} %): "
                                    "check radius_m (v*_model depends on it)", None, evidence)]


def _load(ctx) -> list[Check]:
    f = ctx.rec.frame
    if not ctx.events:
        return []
    fz = np.concatenate([f["normal_load_n"].to_numpy()[e.event.i_rest:e.event.i_end] for e in ctx.events])
    fz = fz[np.isfinite(fz)]
    if not fz.size:
        return []
    mean, nominal = float(np.mean(fz)), ctx.rig.normal_load_n
    if abs(mean / nominal - 1) <= ctx.opt.load_tolerance:
        return []
    return [Check("load_far_from_rig", f"normal_load_n: the measured load after lock averages {mean:.0f} N, the rig "
                                       f"file says {nominal:.0f} N ({100 * (mean / nominal - 1):+.0f} %): a unit (kN "
                                       "vs N) or the wrong rig file?", "normal_load_n",
                  f"mean {mean:.1f} N over {fz.size} samples; rig normal_load_n {nominal:.1f} N")]


def _ring_rate(ctx) -> list[Check]:
    s = ctx.rec.series.get("ring_speed_radps")
    freqs = [e.oscillation.frequency_hz for e in ctx.events if np.isfinite(e.oscillation.frequency_hz)]
    if s is None or s.height < 3 or not freqs:
        return []
    rate = 1.0 / float(np.median(np.diff(s["t_s"].to_numpy())))
    f_mode = max(freqs)
    if rate >= ctx.opt.ring_rate_per_mode * f_mode:
        return []
    return [Check("ring_rate_low", f"ring_speed_radps is sampled at {rate:.0f} Hz, below "
                                   f"{ctx.opt.ring_rate_per_mode:g} x the torsional mode's {f_mode:.1f} Hz: the "
                                   "amplitude windows hold few samples per period", "ring_speed_radps",
                  f"rate {rate:.1f} Hz, mode {f_mode:.2f} Hz")]


def _latency(ctx) -> list[Check]:
    """Cross-correlation of the ring's and the hub's speed variations while rolling (both detrended)."""
    m = _rolling_mask(ctx)
    if m is None or m.sum() < 200:
        return []
    f = ctx.rec.frame
    t = f["t_s"].to_numpy()[m]
    r, w = f["ring_speed_radps"].to_numpy()[m], f["wheel_speed_radps"].to_numpy()[m]
    if not np.all(np.isfinite(r)):
        return []
    dt = float(np.median(np.diff(t)))
    r, w = r - np.polyval(np.polyfit(t, r, 2), t), w - np.polyval(np.polyfit(t, w, 2), t)
    if np.std(r) == 0 or np.std(w) == 0:
        return []
    lags = np.arange(-20, 21)
    n = r.size
    corr = np.array([np.corrcoef(r[max(0, k):n + min(0, k)], w[max(0, -k):n - max(0, k)])[0, 1] for k in lags])
    best = int(np.nanargmax(corr))
    if not corr[best] >= ctx.opt.min_correlation or abs(lags[best]) <= 1:
        return []
    lag_s = float(lags[best] * dt)
    return [Check("ring_hub_latency", f"ring_speed_radps lags wheel_speed_radps by {1e3 * lag_s:.1f} ms while "
                                      f"rolling (cross-correlation {corr[best]:.2f}): a sensor latency or filter "
                                      "shifts the ring against the hub", "ring_speed_radps",
                  f"lag {lags[best]} samples of {1e3 * dt:.2f} ms, correlation {corr[best]:.3f}")]


def _band_rms(t: np.ndarray, x: np.ndarray, lo_hz: float, hi_hz: float) -> float | None:
    """The RMS of ``x`` in [lo_hz, hi_hz] (Welch's periodogram, 0.5 s Hann segments, linear trend
    off each); None where the samples are too few."""
    from scipy import signal

    from .oscillation import uniform

    ok = np.isfinite(x)
    if ok.sum() < 64:
        return None
    tu, xu = uniform(t[ok], x[ok])
    fs = 1.0 / float(tu[1] - tu[0])
    f, p = signal.welch(xu, fs=fs, window="hann", nperseg=int(min(xu.size, round(0.5 * fs))), detrend="linear")
    band = (f >= lo_hz) & (f <= min(hi_hz, 0.45 * fs))
    return float(np.sqrt(np.sum(p[band]) * (f[1] - f[0]))) if band.sum() >= 2 else None


def _swapped(ctx) -> list[Check]:
    """After the lock the hub rests on its brake (a rigid suspension) or moves a little with the
    ring (a compliant one: by the growth mode's eigenvector, ``hub_over_ring``, well under 1); the
    ring oscillates on the sidewall. The torsional band's RMS of hub / ring nearer the inverse of
    the model's ratio than the ratio itself, and above 1, says the channel map swapped them."""
    from ...models.stability import hub_over_ring

    f = ctx.rec.frame
    if "wheel_speed_radps" not in f.columns:
        return []
    out = []
    for ea in ctx.events:
        sl = slice(ea.event.i_rest, ea.event.i_end)
        t = f["t_s"].to_numpy()[sl]
        v = f["dyno_speed_mps"].to_numpy()[sl]
        v_mid = float(np.nanmedian(v)) if np.isfinite(v).any() else 1.0
        f_mode = float(ea.modes.frequencies(v_mid)[0])
        if not np.isfinite(f_mode) or f_mode <= 0:
            continue
        ring = _band_rms(t, f["ring_speed_radps"].to_numpy()[sl], 0.6 * f_mode, 1.6 * f_mode)
        hub = _band_rms(t, f["wheel_speed_radps"].to_numpy()[sl], 0.6 * f_mode, 1.6 * f_mode)
        if ring is None or hub is None or hub <= 0:
            continue
        measured = hub / max(ring, 1e-12)
        try:
            expected = hub_over_ring(ctx.tire, ctx.rig, max(v_mid, 0.1), model=ea.model.model,
                                     normal_load_n=ea.model.normal_load_n)
        except Exception:  # noqa: BLE001 -- no eigenvector, no comparison
            continue
        if not np.isfinite(expected) or measured <= ctx.opt.swap_ratio:
            continue
        if expected > 0 and abs(np.log(measured * expected)) >= abs(np.log(measured / expected)):
            continue  # nearer the model's own ratio than its inverse
        out.append(Check("ring_hub_swapped", f"event {ea.event.index}: after the lock wheel_speed_radps oscillates "
                                             f"{measured:.1f} x as much as ring_speed_radps in the torsional mode's band "
                                             f"({0.6 * f_mode:.0f}-{1.6 * f_mode:.0f} Hz), where the model's mode moves "
                                             f"the hub {expected:.2f} x as much as the ring: the channel map has ring "
                                             "and hub swapped? (the analysis reads the ring's oscillation from the hub's sensor)",
                         "ring_speed_radps", f"band RMS hub {hub:.4g}, ring {ring:.4g} rad/s; model hub/ring "
                                             f"{expected:.3f} at {v_mid:.2f} m/s"))
    return out


def _jitter(ctx) -> list[Check]:
    """A channel whose stamps were arrival times (decoders/timebase.py rebuilt its sample times)."""
    out = []
    for role, ch in ctx.rec.channels.items():
        j = ch.jitter
        if j is None:
            continue
        out.append(Check("timestamps_jitter", f"{role}: its timestamps are arrival times, not sample times "
                                              f"({j.describe()}): its sample times were rebuilt from its "
                                              f"{1 / j.period_s:.4g} Hz rate (a logger that stamps on arrival, a "
                                              "loaded machine: record with the DAQ's own timestamps)", role,
                         f"period {j.period_s:.6g} s, bunched {j.bunched_share:.3f}, spread {j.spread_s:.3g} s, "
                         f"largest step {j.largest_step_s:.3g} s, frames counted lost {j.dropped}"))
    return out


def _shared_source(ctx) -> list[Check]:
    seen: dict[str, str] = {}
    out = []
    for role, ch in ctx.rec.channels.items():
        if ch.source in seen:
            out.append(Check("one_signal_two_roles", f"{seen[ch.source]} and {role} are both read from {ch.source}",
                             role, f"{ch.source}"))
        seen.setdefault(ch.source, role)
    return out


CHECKS: dict[str, Callable] = {
    "unit_contradicts_dbc": _unit_vs_dbc, "saturated": _saturation, "rolling_radius": _rolling_radius,
    "load_far_from_rig": _load, "ring_rate_low": _ring_rate, "ring_hub_latency": _latency,
    "one_signal_two_roles": _shared_source, "ring_hub_swapped": _swapped, "timestamps_jitter": _jitter,
}


@dataclass(frozen=True)
class _Context:
    rec: object
    tire: object
    rig: object
    events: list
    opt: CheckOptions


def run_checks(rec, tire, rig, events, opt: CheckOptions = CheckOptions()) -> tuple[Check, ...]:
    """Every check of ``CHECKS`` on an analyzed recording (``events``: its EventAnalysis list)."""
    from .model_checks import MODEL_CHECKS

    ctx = _Context(rec, tire, rig, list(events), opt)
    return tuple(c for check in (*CHECKS.values(), *MODEL_CHECKS.values()) for c in check(ctx))
