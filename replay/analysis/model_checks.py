"""Does the model describe the data? Each check compares a quantity the log measures without the
model with what the tire and rig files predict for it, and where they contradict each other says
so as a ``Check`` whose code starts with ``model_`` and which names the parameter most likely
wrong and by how much. They run with the consistency checks (checks.py: the same ``Check``, the
same outputs, ``--strict`` exits 4 on them).

| code | measured (no model in it) | predicted |
|---|---|---|
| model_disagrees | v* (or its bound) from the ring's growth rate | the model's Hopf speed at the event's load |
| model_frequency | the ring speed's spectral peak over the locked phase | the model's oscillatory modes at those speeds |
| model_friction | mu from the drum's deceleration, M dv/dt = -mu F_z | the tire file's steady-state friction g(v) + sigma2 v |

Assumptions stated where they are made: the drum is in road-load mode after the lock (MODEL.md:
M v' = -mu F_z, no bearing or wind loss term), the ring's slip velocity is the drum speed once the
hub rests (v_r = v - R omega_r with omega_r oscillating about 0), and the ring's dominant spectral
peak after the lock is one of the model's oscillatory modes.
"""
from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import numpy as np

from ...models.stability import growth_rate
from .result import Status


def _event_rows(ctx, ea, *, v_min_mps: float):
    """(t, v, ring, F_z) on the locked phase of an event: from the hub at rest to the event's end,
    drum above ``v_min_mps``; F_z the rig file's where the log has none."""
    f = ctx.rec.frame
    sl = slice(ea.event.i_rest, ea.event.i_end)
    t, v = f["t_s"].to_numpy()[sl], f["dyno_speed_mps"].to_numpy()[sl]
    ring = f["ring_speed_radps"].to_numpy()[sl]
    fz = (f["normal_load_n"].to_numpy()[sl] if "normal_load_n" in f.columns
          else np.full(t.size, ctx.rig.normal_load_n))
    keep = np.isfinite(v) & (v >= v_min_mps)
    return t[keep], v[keep], ring[keep], fz[keep]


# --- v* ------------------------------------------------------------------------------------------

def factor_root(miss, *, widest: float = 20.0) -> float | None:
    """The factor k in [1/widest, widest] where ``miss(ln k)`` is 0 (brentq on ln k); None where
    the miss has one sign over the whole range (no such factor) or the model cannot be evaluated."""
    from scipy.optimize import brentq

    lo, hi = -math.log(widest), math.log(widest)
    try:
        m_lo, m_hi = miss(lo), miss(hi)
        if not (np.isfinite(m_lo) and np.isfinite(m_hi)) or m_lo * m_hi > 0:
            return None
        return math.exp(brentq(miss, lo, hi, xtol=1e-3))
    except (ValueError, ArithmeticError):
        return None


def _ct_factor_for(ctx, ea, v_target_mps: float) -> float | None:
    """The factor on C_T that puts the model's sigma = 0 at ``v_target_mps`` (the event's load):
    the size of the damping error that would explain the difference."""
    def sigma(log_k: float) -> float:
        t = dataclasses.replace(ctx.tire, ct_nms_per_rad=ctx.tire.ct_nms_per_rad * math.exp(log_k))
        return float(growth_rate(t, ctx.rig, np.array([v_target_mps]), model=ea.model.model,
                                 normal_load_n=ea.model.normal_load_n).sigma_per_s[0])

    return factor_root(sigma)


def _contradiction(ctx, ea, status, meas, ci, bound, model, mci) -> tuple[float | None, str] | None:
    """(the speed the data put v* at, what the data show in words) where the model's v* contradicts
    the measured status, else None."""
    rel = ctx.opt.model_v_star_rel
    if status == Status.MEASURED and meas is not None:
        said = f"v* measured {meas:.2f} m/s" + (f" (95 % {ci[0]:.2f}-{ci[1]:.2f})" if ci else "")
        if model is None:
            return meas, said
        disjoint = ci is not None and mci is not None and (ci[1] < mci[0] or mci[1] < ci[0])
        outside = ci is None or not ci[0] <= model <= ci[1]
        return (meas, said) if disjoint or (outside and abs(model - meas) > rel * meas) else None
    if status == Status.ABOVE and bound is not None and (model is None or model < bound * (1 - rel)):
        return bound, f"the oscillation grows from the lock on (v* >= {bound:.2f} m/s)"
    if status == Status.BELOW and bound is not None and model is not None and model > bound * (1 + rel):
        return bound, f"the oscillation decays down to where the data end (v* <= {bound:.2f} m/s)"
    floor = ctx.opt.v_floor_mps
    if status == Status.STABLE_ABOVE_FLOOR and model is not None and floor * (1 + rel) < model < ea.event.v_rest_mps:
        return None, f"the oscillation decays down to the floor ({floor:.2f} m/s)"
    return None


def _v_star(ctx) -> list:
    from .checks import Check

    out = []
    others = {(int(c.message.split(":")[0].split()[1]), c.code) for c in (*_frequency(ctx), *_friction(ctx))}
    for ea in ctx.events:
        s = ea.summary()
        model, mci = s.v_star_model_mps, s.v_star_model_ci_mps
        meas, ci, bound = s.v_star_measured_mps, s.v_star_measured_ci_mps, s.v_star_measured_bound_mps
        status = s.v_star_measured_status
        model_txt = "none (stable at every speed)" if model is None else (
            f"{model:.2f} m/s" + (f" (95 % {mci[0]:.2f}-{mci[1]:.2f})" if mci else ""))
        found = _contradiction(ctx, ea, status, meas, ci, bound, model, mci)
        if found is None:
            continue
        target, what = found
        k = _ct_factor_for(ctx, ea, target) if target is not None else None
        hint = (f"C_T x{k:.2f} would put the model's v* there; or the friction curve's slope (mu_s - mu_c, vs_mps, "
                "alpha)" if k is not None else "the friction curve's slope (mu_s - mu_c, vs_mps, alpha) or C_T")
        named = [why for code, why in (("model_frequency", "K_T (model_frequency says by how much)"),
                                       ("model_friction", "mu_s and mu_c (model_friction says by how much)"))
                 if (ea.event.index, code) in others]
        if named:
            hint = " and ".join(named) + f"; else {hint}"
        diff = f" ({100 * (model - target) / target:+.0f} %)" if model is not None and target else ""
        out.append(Check("model_disagrees", f"event {ea.event.index}: {what}, the model's v* is {model_txt}{diff}: the "
                                            f"tire file does not describe this tire here; most likely {hint}", None,
                         f"status {status}, measured {meas}, interval {ci}, bound {bound}; model {model}, interval "
                         f"{mci}; C_T factor {k}"))
    return out


# --- the torsional frequency ----------------------------------------------------------------------

def _spectral_peak(t: np.ndarray, x: np.ndarray, *, f_lo_hz: float) -> tuple[float, float] | None:
    """(frequency of the ring speed's highest spectral peak above ``f_lo_hz``, its height over the
    band's median) from Welch's periodogram (1 s Hann segments, linear trend off each, 8x padded,
    the peak placed by a parabola through its bin and the two beside it)."""
    from scipy import signal

    from .oscillation import uniform

    if t.size < 64:
        return None
    tu, xu = uniform(t, x)
    fs = 1.0 / float(tu[1] - tu[0])
    n = int(min(xu.size, round(fs)))
    f, p = signal.welch(xu, fs=fs, window="hann", nperseg=n, nfft=8 * n, detrend="linear")
    band = (f >= f_lo_hz) & (f <= 0.45 * fs)
    if band.sum() < 8:
        return None
    i = int(np.flatnonzero(band)[np.argmax(p[band])])
    height = float(p[i] / max(np.median(p[band]), 1e-300))
    if 0 < i < f.size - 1:
        a, b, c = np.log(np.maximum(p[i - 1:i + 2], 1e-300))
        shift = 0.5 * (a - c) / (a - 2 * b + c) if (a - 2 * b + c) != 0 else 0.0
        return float(f[i] + shift * (f[1] - f[0])), height
    return float(f[i]), height


def scaled_kt(tire, k: float):
    """The tire with its sidewall stiffness (the constant K_T, or every point of its table) x k."""
    if tire.kt_table is not None:
        table = dataclasses.replace(tire.kt_table, tangent_nm_per_rad=tuple(k * x for x in tire.kt_table.tangent_nm_per_rad))
        return dataclasses.replace(tire, kt_table=table)
    return dataclasses.replace(tire, kt_nm_per_rad=tire.kt_nm_per_rad * k)


def _kt_factor_for(ctx, ea, f_hz: float, v_mps: float) -> float | None:
    """The factor on K_T that puts the model's growth mode at ``f_hz`` at ``v_mps`` (the event's load)."""
    def miss(log_k: float) -> float:
        g = growth_rate(scaled_kt(ctx.tire, math.exp(log_k)), ctx.rig, np.array([v_mps]), model=ea.model.model,
                        normal_load_n=ea.model.normal_load_n)
        return float(g.frequency_hz[0]) - f_hz

    return factor_root(miss)


def _frequency(ctx) -> list:
    from .checks import Check

    out = []
    for ea in ctx.events:
        t, v, ring, _ = _event_rows(ctx, ea, v_min_mps=ctx.opt.v_floor_mps)
        ok = np.isfinite(ring)
        if ok.sum() < 64:
            continue
        peak = _spectral_peak(t[ok], ring[ok], f_lo_hz=ctx.opt.min_mode_hz)
        if peak is None or peak[1] < ctx.opt.peak_over_floor:
            continue  # no mode that stands out of the noise: nothing to compare
        f_meas = peak[0]
        speeds = np.quantile(v, [0.1, 0.3, 0.5, 0.7, 0.9])
        modes = np.array([ea.modes.frequencies(x) for x in speeds])  # (speeds, modes), the growth mode first
        growth = float(np.nanmedian(modes[:, 0]))
        near = [float(np.nanmedian(modes[:, j])) for j in range(modes.shape[1])]
        if not np.isfinite(growth) or any(abs(f_meas / m - 1) <= ctx.opt.model_frequency_rel for m in near if m > 0):
            continue
        r = f_meas / growth
        k = _kt_factor_for(ctx, ea, f_meas, float(speeds[2]))
        size = (f"K_T x{k:.2f} would put the model's mode there" if k is not None
                else f"K_T/J_r about x{r * r:.2f} (a lone mode's frequency goes as its square root)")
        out.append(Check("model_frequency", f"event {ea.event.index}: the ring oscillates at {f_meas:.2f} Hz after the "
                                            f"lock, the model's torsional mode is at {growth:.2f} Hz at those speeds "
                                            f"({100 * (r - 1):+.1f} %): K_T (or J_r) is off; {size}", "ring_speed_radps",
                         f"spectral peak {f_meas:.3f} Hz ({peak[1]:.0f}x the band's median), model modes "
                         f"{', '.join(f'{m:.2f}' for m in near)} Hz at {speeds[0]:.2f}-{speeds[-1]:.2f} m/s"))
    return out


# --- friction from the drum ----------------------------------------------------------------------

def _friction(ctx) -> list:
    from scipy import signal

    from .checks import Check
    from .oscillation import uniform

    tire, rig = ctx.tire, ctx.rig
    out = []
    for ea in ctx.events:
        t, v, _, fz = _event_rows(ctx, ea, v_min_mps=ctx.opt.friction_v_min_mps)
        if t.size < 50 or t[-1] - t[0] < 4 * ctx.opt.friction_window_s:
            continue
        tu, vu = uniform(t, v)
        dt = float(tu[1] - tu[0])
        n = int(round(ctx.opt.friction_window_s / dt)) | 1
        if n < 5 or vu.size < 3 * n:
            continue
        dv = signal.savgol_filter(vu, n, 2, deriv=1, delta=dt)[n:-n]  # the ends' fits are one-sided
        vv = vu[n:-n]
        fzu = np.interp(tu[n:-n], t, np.nan_to_num(fz, nan=rig.normal_load_n))
        mu_meas = -rig.drum_mass_kg * dv / fzu
        g = tire.mu_c + (tire.mu_s - tire.mu_c) * np.exp(-np.abs(vv / tire.vs_mps) ** tire.alpha)
        mu_model = g + tire.sigma2_s_per_m * vv  # steady-state LuGre at slip velocity v (the hub at rest)
        ok = np.isfinite(mu_meas) & np.isfinite(mu_model)
        if ok.sum() < 20:
            continue
        ratio = float(np.sum(mu_meas[ok] * mu_model[ok]) / np.sum(mu_model[ok] ** 2))
        if abs(ratio - 1) <= ctx.opt.model_friction_rel:
            continue
        out.append(Check("model_friction", f"event {ea.event.index}: the drum decelerates as if mu were "
                                           f"{np.median(mu_meas[ok]):.2f} (M dv/dt = -mu F_z with the rig file's "
                                           f"drum_mass_kg {rig.drum_mass_kg:g}), the tire file's friction gives "
                                           f"{np.median(mu_model[ok]):.2f} at those speeds ({100 * (ratio - 1):+.0f} %):"
                                           f" mu_s and mu_c about x{ratio:.2f}, or drum_mass_kg about x{1 / ratio:.2f} "
                                           "(the drum alone sees only mu F_z / M)", "dyno_speed_mps",
                         f"least-squares ratio {ratio:.3f} over {int(ok.sum())} samples, "
                         f"{vv[ok].min():.2f}-{vv[ok].max():.2f} m/s"))
    return out


MODEL_CHECKS: dict[str, Callable] = {"model_disagrees": _v_star, "model_frequency": _frequency,
                                     "model_friction": _friction}
