"""Parameter identification from measured braking events (the paper's section 4).

Friction (docs/model.md): with v_s and α held fixed and steady-state LuGre (μ = g(v)), μ_s and μ_c
are the least-squares fit of the drum speed integrated from ``M·v̇ = −g(v)·F_z(t)`` (measured
load, same initial speed) to the measured drum speed over the locked phase. The fit stops at
``v_min_mps`` (near rest g' is unbounded and the drum stops within a sample).

Damping: C_T from the decaying oscillation just after lock (above v*): one damped sinusoid
``A·exp(σ t)·sin(2π f t + φ)`` (magnitude, phase, decay, frequency) per oscillatory mode of the
model, plus a linear trend, fitted to the measured sidewall twist; C_T is the value whose
frozen-speed modal decay rates (stiffness given) best match the fitted ones. The mode that
identifies C_T is the torsional one: for a stiff tire (tire 1, K_T 53000) it is the ~100 Hz
mode, the 19 Hz one being the hub on the suspension, which C_T hardly damps.

Models never import decoders: these functions take arrays.
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass, replace

import numpy as np
from numba import njit
from scipy import optimize

from . import kernel as k
from .errors import IdentificationError
from .params import Rig, Tire
from .stability import frozen_jacobian
from .system import pack

MU_BOUNDS = ((0.05, 0.05), (3.0, 3.0))


@dataclass(frozen=True)
class DrumEvent:
    """The locked phase of one test: from lock to the drum stop."""

    t_s: np.ndarray
    dyno_speed_mps: np.ndarray
    normal_load_n: np.ndarray
    # the measured ring speed: the slip the friction sees is v - R omega_ring, not v (below v*
    # the ring oscillates by several rad/s, and the mean of g over that swing is not g(v));
    # None: the ring taken as still
    ring_speed_radps: np.ndarray | None = None


@dataclass(frozen=True)
class FrictionFit:
    mu_s: float
    mu_c: float
    mu_s_sd: float  # spread over the tests (0 for one test: then the fit's standard error)
    mu_c_sd: float
    per_test: tuple[tuple[float, float], ...]
    residual_rms_mps: float
    n_tests: int


@dataclass(frozen=True)
class DampingFit:
    ct_nms_per_rad: float
    ct_se_nms_per_rad: float
    modes: tuple  # Mode per fitted oscillatory mode
    trend: tuple[float, float]  # c0 [rad], c1 [rad/s] of the fitted linear trend
    residual_rms_rad: float
    t_from_s: float
    t_to_s: float
    frequency_hz: float  # of the largest mode

    def response(self, t_s: np.ndarray) -> np.ndarray:
        """The fitted curve (trend + damped modes) at times ``t_s`` of the log."""
        p = [*self.trend]
        for m in self.modes:
            p += [m.amplitude, m.sigma_per_s, m.frequency_hz, m.phase_rad]
        return damped_modes(np.asarray(t_s, float) - self.t_from_s, *p)


def initial_speed(ev: DrumEvent, *, span_s: float = 0.05) -> float:
    """The drum speed at the event's first sample: a line through the first ``span_s`` evaluated
    there (the drum decelerates ~4 m/s^2: a plain average would start ~0.05 m/s low)."""
    t = ev.t_s - ev.t_s[0]
    m = (t <= span_s) & np.isfinite(ev.dyno_speed_mps)
    if m.sum() < 3:
        return float(ev.dyno_speed_mps[0])
    return float(np.polyval(np.polyfit(t[m], ev.dyno_speed_mps[m], 1), 0.0))


@njit(cache=True)
def _drum_rk4(t, fz, rw, v0, mu_s, mu_c, vs, alpha, mass, v_stop):
    """M v' = -g(v - R omega_ring) F_z(t) on the samples' own time grid (classic RK4, F_z and
    R omega_ring = ``rw`` linear between samples); 0 from the first sample where v falls below
    v_stop (the drum has stopped)."""
    out = np.zeros(t.size)
    v = v0
    out[0] = v
    for i in range(t.size - 1):
        h = t[i + 1] - t[i]
        fa, fb = fz[i], fz[i + 1]
        fm = 0.5 * (fa + fb)
        ra, rb = rw[i], rw[i + 1]
        rm = 0.5 * (ra + rb)
        k1 = -k.stribeck(max(v - ra, 0.0), mu_s, mu_c, vs, alpha) * fa / mass
        k2 = -k.stribeck(max(v + 0.5 * h * k1 - rm, 0.0), mu_s, mu_c, vs, alpha) * fm / mass
        k3 = -k.stribeck(max(v + 0.5 * h * k2 - rm, 0.0), mu_s, mu_c, vs, alpha) * fm / mass
        k4 = -k.stribeck(max(v + h * k3 - rb, 0.0), mu_s, mu_c, vs, alpha) * fb / mass
        v = v + h * (k1 + 2 * k2 + 2 * k3 + k4) / 6.0
        if v < v_stop:
            break
        out[i + 1] = v
    return out


@njit(cache=True)
def _lugre_along(t, vr, w_abs, mu_s, mu_c, vs, alpha, s0, s1, s2, kappa_r):
    """The LuGre friction coefficient driven by a measured slip history ``vr`` [m/s] (and ring
    speed magnitude ``w_abs`` [rad/s] for the patch term): the bristle equation
    z' = v_r - (s0 |v_r| / g(v_r) + kappa R |w|) z integrated exactly for slip held over each
    sample interval (its relaxation, ~1 ms at 1 m/s, is not resolved by the samples otherwise);
    mu = s0 z + s1 z' + s2 v_r. Starts in the steady state of the first sample."""
    n = t.size
    mu = np.empty(n)
    g0 = k.stribeck(vr[0], mu_s, mu_c, vs, alpha)
    z = np.sign(vr[0]) * g0 / s0
    for i in range(n):
        g = k.stribeck(vr[i], mu_s, mu_c, vs, alpha)
        a = s0 * abs(vr[i]) / g + kappa_r * w_abs[i]
        zdot = vr[i] - a * z
        mu[i] = s0 * z + s1 * zdot + s2 * vr[i]
        if i + 1 < n:
            h = t[i + 1] - t[i]
            if a * h > 1e-9:
                zs = vr[i] / a
                z = zs + (z - zs) * np.exp(-a * h)
            else:
                z = z + vr[i] * h
    return mu


def _filled(t: np.ndarray, x: np.ndarray) -> np.ndarray:
    ok = np.isfinite(x)
    return np.interp(t, t[ok], x[ok]) if ok.sum() >= 2 else np.zeros(t.size)


def drum_speed_model(ev: DrumEvent, mu_s: float, mu_c: float, tire: Tire, rig: Rig, *, v_min_mps: float,
                     v0_mps: float | None = None, vs_mps: float | None = None,
                     alpha: float | None = None) -> np.ndarray:
    """The drum speed predicted at the event's samples from ``M v' = -mu F_z``.

    With the measured ring speed: mu is LuGre's, driven by the measured slip v - R omega_ring
    (``_lugre_along``; below v* the ring swings by several rad/s and the slip reaches stick, where
    g(v) is not the friction), and the drum speed is its integral from ``v0``. Without it: the
    ring taken as still and steady-state friction, mu = g(v), integrated with v itself (RK4)."""
    t = np.ascontiguousarray(ev.t_s - ev.t_s[0], float)
    fz = np.ascontiguousarray(ev.normal_load_n, float)
    v0 = initial_speed(ev) if v0_mps is None else float(v0_mps)
    vs = float(vs_mps or tire.vs_mps)
    al = float(alpha or tire.alpha)
    if ev.ring_speed_radps is None:
        return _drum_rk4(t, fz, np.zeros(t.size), v0, float(mu_s), float(mu_c), vs, al, float(rig.drum_mass_kg),
                         0.5 * v_min_mps)
    w = _filled(t, np.asarray(ev.ring_speed_radps, float))
    vr = np.ascontiguousarray(_filled(t, np.asarray(ev.dyno_speed_mps, float)) - tire.radius_m * w)
    mu = _lugre_along(t, vr, np.ascontiguousarray(np.abs(w)), float(mu_s), float(mu_c), vs, al,
                      float(tire.sigma0_per_m), float(tire.sigma1_s_per_m), float(tire.sigma2_s_per_m),
                      float(tire.kappa_per_m * tire.radius_m))
    decel = mu * fz / rig.drum_mass_kg
    v = v0 - np.concatenate([[0.0], np.cumsum(0.5 * (decel[1:] + decel[:-1]) * np.diff(t))])
    stopped = np.nonzero(v < 0.5 * v_min_mps)[0]
    if stopped.size:
        v[stopped[0]:] = 0.0
    return v


FRICTION_PARAMETERS = ("mu_s", "mu_c", "vs", "alpha")
FRICTION_BOUNDS = {"mu_s": (0.05, 3.0), "mu_c": (0.05, 3.0), "vs": (0.05, 100.0), "alpha": (0.1, 5.0)}
FRICTION_SCALES = {"mu_s": 0.1, "mu_c": 0.1, "vs": 1.0, "alpha": 0.1}


@dataclass(frozen=True)
class FrictionEventFit:
    """One test's friction fit: the free parameters' values, their covariance (the fit's own,
    residual-scaled), the rms residual of the drum speed."""

    free: tuple[str, ...]
    values: dict
    covariance: np.ndarray  # over ``free``, in that order
    residual_rms_mps: float
    n_samples: int

    def se(self, name: str) -> float:
        return float(np.sqrt(self.covariance[self.free.index(name), self.free.index(name)]))


def fit_friction_event(ev: DrumEvent, tire: Tire, rig: Rig, *, free: tuple[str, ...] = ("mu_s", "mu_c"),
                       v_min_mps: float = 0.3) -> FrictionEventFit:
    """Least squares of the integrated drum speed to the measured one over one locked phase;
    the ``free`` friction parameters (of FRICTION_PARAMETERS) fitted, the others the tire's."""
    free = tuple(x for x in FRICTION_PARAMETERS if x in free)
    use = ev.dyno_speed_mps > v_min_mps
    if use.sum() < 20:
        raise IdentificationError(f"the drum is above {v_min_mps} m/s for only {int(use.sum())} samples")
    v0 = initial_speed(ev)
    fixed = {"mu_s": tire.mu_s, "mu_c": tire.mu_c, "vs": tire.vs_mps, "alpha": tire.alpha}

    def model(x):
        val = {**fixed, **dict(zip(free, x[:-1], strict=True))}
        return drum_speed_model(ev, val["mu_s"], val["mu_c"], tire, rig, v_min_mps=v_min_mps, v0_mps=v0 + x[-1],
                                vs_mps=val["vs"], alpha=val["alpha"])

    def resid(x):  # the last unknown: the initial speed's correction (the start is measured too, with noise)
        return (model(x) - ev.dyno_speed_mps)[use]

    # a coarse grid over (mu_s, mu_c) first — they trade off and a local start can stall; the grid
    # starts from no tire's values (mu_s in 0.3..2, mu_c <= mu_s)
    start = {**fixed}
    if "mu_s" in free or "mu_c" in free:
        grid = [(a, b) for a in np.linspace(0.3, 2.0, 18) for b in np.linspace(0.2, 1.6, 15) if b <= a]
        if "mu_s" not in free:
            grid = [(fixed["mu_s"], b) for b in np.linspace(0.2, 1.6, 29)]
        if "mu_c" not in free:
            grid = [(a, fixed["mu_c"]) for a in np.linspace(0.3, 2.0, 35)]

        def grid_cost(ab):
            x = [ab[0] if n == "mu_s" else ab[1] if n == "mu_c" else fixed[n] for n in free] + [0.0]
            return float(np.sum(resid(np.array(x)) ** 2))

        best = min(grid, key=grid_cost)
        start.update(mu_s=best[0], mu_c=best[1])
    x0 = np.array([start[n] for n in free] + [0.0])
    lo = [FRICTION_BOUNDS[n][0] for n in free] + [-0.5]
    hi = [FRICTION_BOUNDS[n][1] for n in free] + [0.5]
    res = optimize.least_squares(resid, x0, bounds=(lo, hi), x_scale=[FRICTION_SCALES[n] for n in free] + [0.01],
                                 diff_step=1e-4)
    dof = max(1, int(use.sum()) - x0.size)
    s2 = float(res.fun @ res.fun) / dof
    try:
        cov = np.linalg.inv(res.jac.T @ res.jac) * s2
    except np.linalg.LinAlgError:
        cov = np.full((x0.size, x0.size), np.nan)
    return FrictionEventFit(free, dict(zip(free, map(float, res.x[:-1]), strict=True)), cov[:-1, :-1],
                            float(np.sqrt(np.mean(res.fun ** 2))), int(use.sum()))


def fit_friction(events: list[DrumEvent], tire: Tire, rig: Rig, *, v_min_mps: float = 0.3) -> FrictionFit:
    """mu_s and mu_c per test, averaged over the tests (spread as the sd; one test: its standard error)."""
    if not events:
        raise IdentificationError("no braking event to fit friction to")
    fits = [fit_friction_event(ev, tire, rig, v_min_mps=v_min_mps) for ev in events]
    xs = np.array([[f.values["mu_s"], f.values["mu_c"]] for f in fits])
    rms = float(np.sqrt(np.mean([f.residual_rms_mps ** 2 for f in fits])))
    sd = xs.std(axis=0, ddof=1) if len(fits) > 1 else np.array([fits[0].se("mu_s"), fits[0].se("mu_c")])
    mean = xs.mean(axis=0)
    return FrictionFit(float(mean[0]), float(mean[1]), float(sd[0]), float(sd[1]),
                       tuple((float(a), float(b)) for a, b in xs), rms, len(fits))


def damped_modes(t, *p):
    """c0 + c1 t + sum_i a_i exp(s_i t) sin(2 pi f_i t + phi_i); p = (c0, c1, a1, s1, f1, phi1, a2, ...)."""
    out = p[0] + p[1] * t
    for i in range(2, len(p), 4):
        a, sg, f, ph = p[i: i + 4]
        out = out + a * np.exp(sg * t) * np.sin(2 * np.pi * f * t + ph)
    return out


@dataclass(frozen=True)
class Mode:
    sigma_per_s: float
    sigma_se_per_s: float
    frequency_hz: float
    amplitude: float
    phase_rad: float


def fit_modes(t_s: np.ndarray, x: np.ndarray,
              guesses: list[tuple[float, float]]) -> tuple[list[Mode], tuple[float, float], float]:
    """Least-squares sum of damped sinusoids (magnitude, phase, decay, frequency each) plus a linear
    trend; ``guesses`` are (sigma, frequency) starting points. Returns the modes (amplitude and
    frequency positive, the same curve), the trend (c0, c1) and the rms residual."""
    t = t_s - t_s[0]
    amp0 = float(np.std(x)) * np.sqrt(2)
    best = None
    rng = np.random.default_rng(0)
    for _trial in range(12):
        p0 = [float(np.mean(x)), 0.0]
        for sg, f in guesses:
            p0 += [amp0 / len(guesses), sg, f, float(rng.uniform(0, 2 * np.pi))]
        try:
            with np.errstate(over="ignore"), warnings.catch_warnings():
                warnings.simplefilter("ignore", optimize.OptimizeWarning)  # an infinite covariance is rejected below
                p, cov = optimize.curve_fit(damped_modes, t, x, p0=p0, maxfev=20000)
        except (RuntimeError, ValueError):
            continue
        r = x - damped_modes(t, *p)
        cost = float(r @ r)
        if np.all(np.isfinite(cov)) and (best is None or cost < best[0]):
            best = (cost, p, cov)
    if best is None:
        raise IdentificationError("the damped-oscillation fit did not converge")
    cost, p, cov = best
    se = np.sqrt(np.diag(cov))
    modes = []
    for i in range(2, len(p), 4):
        a, sg, f, ph = p[i: i + 4]
        if f < 0:  # a sin(-wt + ph) = -a sin(wt - ph)
            a, f, ph = -a, -f, -ph
        if a < 0:
            a, ph = -a, ph + np.pi
        modes.append(Mode(float(sg), float(se[i + 1]), float(f), float(a), float(np.mod(ph, 2 * np.pi))))
    return modes, (float(p[0]), float(p[1])), float(np.sqrt(cost / t.size))


def model_modes(tire: Tire, rig: Rig, ct: float, v_mps: np.ndarray, fz_n: np.ndarray, *, model=None) -> np.ndarray:
    """(speeds, oscillatory modes, [sigma, f_hz]) of the frozen-speed model at each (v, F_z)."""
    p, tab = pack(replace(tire, ct_nms_per_rad=float(ct)), rig, model=model)
    rows = []
    for v, fz in zip(v_mps, fz_n, strict=True):
        p[k.FZ] = fz
        lam = np.linalg.eigvals(frozen_jacobian(float(v), p, tab))
        lam = lam[lam.imag > 1e-6]
        lam = lam[np.argsort(lam.imag)]
        rows.append(np.c_[lam.real, lam.imag / (2 * np.pi)])
    return np.array(rows)


def _sigma_at(modes_model: np.ndarray, f_hz: float) -> float:
    """Mean over the speeds of the decay rate of the model mode nearest to f_hz."""
    j = int(np.argmin(np.abs(modes_model[0, :, 1] - f_hz)))
    return float(np.mean(modes_model[:, j, 0]))


def fit_damping(t_s, twist_rad, v_mps, fz_n, tire: Tire, rig: Rig, *, model: int | None = None,
                n_speeds: int = 5, systematic: float = 0.03, ct_bounds=(1e-3, 50.0)) -> DampingFit:
    """C_T from the free oscillation just after lock (arrays of that segment only).

    Every oscillatory mode of the model is fitted in the measured sidewall twist (ring minus hub
    angle: the coordinate C_T acts on); C_T is the value whose modal decay rates best match the
    fitted ones, each weighted by its standard error plus ``systematic`` x |sigma| (the frozen-speed
    model ignores the deceleration and amplitude effects: a mode that C_T hardly moves then carries
    no weight). The stiffness (K_T or the table) is the tire file's.
    """
    t_s, x = np.asarray(t_s, float), np.asarray(twist_rad, float)
    ok = np.isfinite(x) & np.isfinite(v_mps) & np.isfinite(fz_n)
    t_s, x, v_mps, fz_n = t_s[ok], x[ok], np.asarray(v_mps, float)[ok], np.asarray(fz_n, float)[ok]
    if t_s.size < 100 or t_s[-1] - t_s[0] < 0.15:
        raise IdentificationError(f"the oscillation segment is too short ({t_s[-1] - t_s[0] if t_s.size else 0:.2f} s) to fit")
    pick = np.linspace(0, t_s.size - 1, n_speeds).astype(int)
    vv, ff = v_mps[pick], fz_n[pick]
    guess = model_modes(tire, rig, tire.ct_nms_per_rad, vv[:1], ff[:1], model=model)[0]
    modes, trend, rms = fit_modes(t_s, x, [(float(sg), float(f)) for sg, f in guess])
    if not all(m.sigma_per_s < 0 for m in modes):
        raise IdentificationError("the oscillation does not decay in this segment (a fitted mode grows): "
                         "fit C_T above v*, where it decays")
    tol = np.array([m.sigma_se_per_s + systematic * abs(m.sigma_per_s) for m in modes])
    fit = np.array([m.sigma_per_s for m in modes])

    def sig(ct):
        mm = model_modes(tire, rig, ct, vv, ff, model=model)
        return np.array([_sigma_at(mm, m.frequency_hz) for m in modes])

    def cost(log_ct):
        return float(np.sum(((sig(np.exp(log_ct)) - fit) / tol) ** 2))

    lo, hi = np.log(ct_bounds[0]), np.log(ct_bounds[1])
    grid = np.linspace(lo, hi, 25)
    g0 = grid[int(np.argmin([cost(g) for g in grid]))]
    res = optimize.minimize_scalar(cost, bounds=(max(lo, g0 - 0.5), min(hi, g0 + 0.5)), method="bounded",
                                   options={"xatol": 1e-5})
    ct = float(np.exp(res.x))
    if ct <= ct_bounds[0] * 1.01 or ct >= ct_bounds[1] * 0.99:
        raise IdentificationError(f"no C_T in [{ct_bounds[0]:g}, {ct_bounds[1]:g}] Nm s/rad matches the measured decay "
                         f"(fitted sigma: {', '.join(f'{s:.2f}' for s in fit)} 1/s)")
    d = (sig(ct * 1.01) - sig(ct * 0.99)) / (0.02 * ct)
    info = float(np.sum((d / tol) ** 2))
    ct_se = float(1 / np.sqrt(info)) if info > 0 else float("nan")
    main = max(modes, key=lambda m: m.amplitude)
    return DampingFit(ct, ct_se, tuple(modes), trend, rms, float(t_s[0]), float(t_s[-1]), main.frequency_hz)
