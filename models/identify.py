"""Friction identification from measured braking events (the paper's section 4).

Friction (docs/model.md): mu_s and mu_c (and v_s, alpha on request) are the least-squares fit
of the drum speed predicted from ``M·v̇ = −μ·F_z(t)`` (measured load, same initial speed) to
the measured drum speed over the locked phase. With the measured ring speed, μ is LuGre's
driven by the measured slip v − R·ω_ring (below v* the ring swings by several rad/s, up to
stick, where g(v) is not the friction); without it, μ = g(v). The fit stops at ``v_min_mps``
(near rest g' is unbounded and the drum stops within a sample).

The torsion parameters (C_T, K_T) are fitted by replay/analysis/torsion_fit.py (output error
of the whole model on the measured speeds). Models never import decoders: these functions
take arrays.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from . import kernel as k
from .errors import IdentificationError
from .jit_cache import announce_compiling
from .params import Rig, Tire

announce_compiling()  # one line on stderr when kernels start compiling (a cold cache)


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
    """The friction of a set of tests: mean mu_s and mu_c, their spread, each test's (mu_s, mu_c) and
    the rms residual of the drum speed (m/s)."""
    mu_s: float
    mu_c: float
    mu_s_sd: float  # spread over the tests (0 for one test: then the fit's standard error)
    mu_c_sd: float
    per_test: tuple[tuple[float, float], ...]
    residual_rms_mps: float
    n_tests: int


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
        """The standard error of free parameter ``name`` (from the fit's covariance)."""
        return float(np.sqrt(self.covariance[self.free.index(name), self.free.index(name)]))


def lack_of_fit_factor(residuals: np.ndarray, *, noise_sd: float | None = None, cap: float = 400.0) -> float:
    """How many samples one independent residual is worth: (1 + rho) / (1 - rho) for the residuals'
    lag-1 autocorrelation rho (an AR(1) series' effective sample size, n (1 - rho) / (1 + rho)).
    White measurement noise: ~1. A law the model cannot represent leaves a smooth, systematic
    residual (rho near 1): the residual-scaled covariance, which counts every sample as
    independent, is then widened by as much (capped at ``cap``: a residual smooth over hundreds of
    samples says nothing more). With ``noise_sd`` (the channel's own noise) only the share of the
    residual's variance beyond the noise carries the factor."""
    r = np.asarray(residuals, float)
    r = r[np.isfinite(r)]
    if r.size < 8:
        return 1.0
    r = r - np.mean(r)
    var = float(np.dot(r, r))
    if var <= 0:
        return 1.0
    rho = float(np.clip(np.dot(r[:-1], r[1:]) / var, 0.0, 0.9999))
    factor = min(cap, (1 + rho) / (1 - rho))
    if noise_sd is not None and np.isfinite(noise_sd):
        excess = max(0.0, 1.0 - noise_sd ** 2 / (var / r.size))
        factor = 1.0 + (factor - 1.0) * excess
    return float(factor)


def block_jackknife_sd(resid, x: np.ndarray, n: int, *, blocks: int, **least_squares) -> np.ndarray:
    """The delete-a-block jackknife's standard deviation of the least-squares solution ``x`` of
    ``resid`` (its ``n`` residuals): refitted ``blocks`` times, each time without one contiguous
    block of residuals, sd^2 = (g - 1) / g * sum (x_i - mean)^2.

    Why: the residual-scaled covariance assumes the model is the data's law. When it is not (a
    friction law LuGre cannot represent, a fading pad), the parts of the event ask for different
    parameters and the fit's value depends on which speeds the event visited: the jackknife
    measures that dependence from the data (for the right law it estimates the same sampling
    spread). Contiguous blocks, few of them: a law's misfit is smooth over the whole event
    (assumption: g = 5 blocks, a conventional group jackknife; 8 gave 0.6-0.7 of its spread)."""
    from scipy import optimize
    idx = np.array_split(np.arange(n), blocks)
    sols = []
    for b in idx:
        keep = np.ones(n, bool)
        keep[b] = False
        r = optimize.least_squares(lambda y, keep=keep: resid(y)[keep], x, **least_squares)
        sols.append(r.x)
    sols = np.array(sols)
    return np.sqrt((blocks - 1) / blocks * np.sum((sols - sols.mean(axis=0)) ** 2, axis=0))


def fit_friction_event(ev: DrumEvent, tire: Tire, rig: Rig, *, free: tuple[str, ...] = ("mu_s", "mu_c"),
                       v_min_mps: float = 0.3, jackknife_blocks: int = 5) -> FrictionEventFit:
    """Least squares of the integrated drum speed to the measured one over one locked phase;
    the ``free`` friction parameters (of FRICTION_PARAMETERS) fitted, the others the tire's.

    The covariance: the residual-scaled one, widened by the residuals' correlation
    (``lack_of_fit_factor``), and each standard deviation at least the delete-a-block jackknife's
    over ``jackknife_blocks`` blocks (``block_jackknife_sd``; 0: none), correlations kept."""
    from scipy import optimize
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
    solver = dict(bounds=(lo, hi), x_scale=[FRICTION_SCALES[n] for n in free] + [0.01], diff_step=1e-4)
    res = optimize.least_squares(resid, x0, **solver)
    dof = max(1, int(use.sum()) - x0.size)
    s2 = float(res.fun @ res.fun) / dof
    try:
        # the drum speed's own noise from its second differences (white noise: var(d2) = 6 sd^2)
        noise = float(np.std(np.diff(ev.dyno_speed_mps[use], 2)) / np.sqrt(6.0))
        cov = np.linalg.inv(res.jac.T @ res.jac) * s2 * lack_of_fit_factor(res.fun, noise_sd=noise)
    except np.linalg.LinAlgError:
        cov = np.full((x0.size, x0.size), np.nan)
    if jackknife_blocks >= 2 and np.all(np.isfinite(cov)):
        sd = np.sqrt(np.diag(cov))
        jk = block_jackknife_sd(resid, res.x, res.fun.size, blocks=jackknife_blocks, **solver)
        scale = np.where(sd > 0, np.maximum(sd, jk) / np.where(sd > 0, sd, 1.0), 1.0)
        cov = cov * np.outer(scale, scale)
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
