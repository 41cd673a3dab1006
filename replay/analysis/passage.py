"""What separates a braking test's growth of the ring speed's envelope from the model's
frozen-speed, zero-amplitude sigma(v) (docs/estimation.md, "A test's v* and the model's"), from the
model itself, tabulated over the drum speed for the estimator (``ModeModel``):

- **rate**: the growth mode's shape changes with the drum speed, and a decelerating drum carries
  the oscillation through them. First-order adiabatic theory: with u(v), w(v) the mode's right
  and left eigenvectors (wᵀu = 1), the ring speed's amplitude grows at
  sigma(v) + v̇ · Re(d ln u_r/dv − wᵀ du/dv); ``rate_per_mps`` is the bracket [1/(m/s)], times
  the measured v̇ [m/s²] an addition to sigma [1/s]. Invariant to the eigenvector's scaling.
- **amplitude**: the κ R |ω_r| z term of the bristle equation is not smooth at the locked ring's
  ω_r = 0; its first harmonic and its mean act in proportion to the amplitude A: sigma(v, A) ≈
  sigma(v) + gamma(v) A. ``gamma_per_s_per_radps`` is measured on the model's own nonlinear
  equations at a frozen drum speed (``models.simulate``, drum "frozen"): the ring kicked by
  ``KICK_RADPS``, its peaks' log-slope against the linear sigma at that speed, per rad/s of the
  peaks' mean amplitude. The independent generator agrees (bench/bench_amplitude_bias.py: −0.037
  vs −0.038 1/s per rad/s at v*, K_T 15000).

Both are the model's (the tire file's parameters): small terms next to sigma, which the fit
removes from the measured log-amplitude before reading sigma(v) and v* (``growth_fit``).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...models import Rig, Tire, pack
from ...models import kernel as k
from ...models.stability import frozen_jacobian

KICK_RADPS = 0.5  # the amplitude the frozen runs start at (the effect is linear in A up to ~1 rad/s)
SPAN_S = (0.15, 0.9)  # the frozen run's stretch whose peaks are fitted (after the kick's transient)
AMPLITUDE_AT = (0.85, 1.0, 1.15)  # where the amplitude term is measured, times the model's v*


def _growth_mode(jac: np.ndarray) -> tuple[complex, np.ndarray, np.ndarray]:
    """(lambda, u, w) of the oscillatory eigenvalue with the largest real part, wᵀu = 1."""
    lam, right = np.linalg.eig(jac)
    osc = np.flatnonzero(lam.imag > 1e-6)
    i = int(osc[np.argmax(lam[osc].real)]) if osc.size else int(np.argmax(lam.real))
    lam_l, left = np.linalg.eig(jac.T)
    w = left[:, int(np.argmin(np.abs(lam_l - lam[i])))]
    u = right[:, i]
    return lam[i], u, w / (w @ u)


def hub_ratio(v_mps: np.ndarray, p: np.ndarray, tab) -> np.ndarray | None:
    """|u_w / u_r| of the growth mode at each speed: the hub speed's oscillation per unit of the
    ring speed's (the joint fit's fixed shape, growth_fit.py); None on a rigid suspension, whose
    hub does not move."""
    if k.n_states(p) < 5:
        return None
    out = np.zeros(np.size(v_mps))
    for j, v in enumerate(np.atleast_1d(v_mps)):
        _, u, _ = _growth_mode(frozen_jacobian(float(v), p, tab))
        out[j] = abs(u[k.W_W] / u[k.W_R]) if abs(u[k.W_R]) > 0 else np.nan
    return out


def rate_per_mps(v_mps: np.ndarray, p: np.ndarray, tab, *, dv: float = 1e-4) -> np.ndarray:
    """Re(d ln u_r/dv − wᵀ du/dv) at each speed [1/(m/s)] (see the module doc)."""
    out = np.zeros(np.size(v_mps))
    for j, v in enumerate(np.atleast_1d(v_mps)):
        _, u, w = _growth_mode(frozen_jacobian(float(v), p, tab))
        _, u2, _ = _growth_mode(frozen_jacobian(float(v) + dv, p, tab))
        u2 = u2 * (w @ u) / (w @ u2)  # the gauge wᵀu(v + dv) = 1: then wᵀ du = 0 to first order
        du = (u2 - u) / dv
        out[j] = float((du[k.W_R] / u[k.W_R] - w @ du).real) if abs(u[k.W_R]) > 0 else 0.0
    return out


def _frozen_growth(tire, rig, *, model, normal_load_n: float, v_mps: float,
                   kick_radps: float = KICK_RADPS) -> tuple[float, float] | None:
    """(sigma [1/s], mean peak amplitude [rad/s]) of the nonlinear model at a frozen drum speed, the
    ring kicked by ``kick_radps``."""
    from scipy.signal import find_peaks

    from ...models.simulate import locked_initial_state, simulate

    y0 = locked_initial_state(tire, rig, v0_mps=v_mps, model=model, normal_load_n=normal_load_n,
                              ring_speed_radps=kick_radps)
    t = np.arange(0.0, SPAN_S[1], 5e-4)
    run = simulate(tire, rig, y0=y0, t_end_s=SPAN_S[1], t_eval_s=t, model=model, drum="frozen",
                   normal_load_n=normal_load_n, rtol=1e-8)
    w = np.asarray(run.ring_speed_radps, float)
    if not np.isfinite(w).all():
        return None
    late = t > SPAN_S[0]
    w = w - np.mean(w[late])
    pk, _ = find_peaks(np.abs(w), distance=8)
    pk = pk[t[pk] > SPAN_S[0]]
    if pk.size < 6:
        return None
    return float(np.polyfit(t[pk], np.log(np.abs(w[pk])), 1)[0]), float(np.abs(w[pk]).mean())


def gamma_per_s_per_radps(tire, rig, *, model, normal_load_n: float, v_mps: np.ndarray,
                          sigma_per_s: np.ndarray) -> np.ndarray:
    """gamma(v) at each of ``v_mps`` [1/s per rad/s]: measured about the model's v* (the fastest
    crossing on the grid: where the amplitude decides v*, and where the frozen run's amplitude
    stays near its kick), at ``AMPLITUDE_AT`` times it, interpolated, held beyond; zeros where the
    model has no v* or a run fails."""
    up = np.flatnonzero((sigma_per_s[:-1] > 0) & (sigma_per_s[1:] <= 0))  # destabilizing crossings, v rising
    if not up.size:
        return np.zeros(np.size(v_mps))
    j = int(up[-1])
    v_star = float(np.interp(0.0, [sigma_per_s[j + 1], sigma_per_s[j]], [v_mps[j + 1], v_mps[j]]))
    at = v_star * np.asarray(AMPLITUDE_AT)
    gam = []
    for v in at:
        got = _frozen_growth(tire, rig, model=model, normal_load_n=normal_load_n, v_mps=float(v))
        lin = float(np.interp(v, v_mps, sigma_per_s))
        gam.append(0.0 if got is None or got[1] <= 0 else (got[0] - lin) / got[1])
    return np.interp(v_mps, at, np.asarray(gam))


@dataclass(frozen=True)
class PassageModel:
    """The tire file's model at one load, for what a test's passage through v* shifts it by
    (``passage_correction.py``): the rate term's bracket at a speed and, at a speed and an
    amplitude, sigma(v, A) - sigma(v, 0) of the nonlinear equations. Evaluated where v* was
    measured (two short frozen runs, ~2 ms each), not tabulated: an estimate stays picklable."""
    tire: Tire
    rig: Rig
    model: int | None
    normal_load_n: float

    def rate_per_mps(self, v_mps: float) -> float:
        """The rate term's bracket at ``v_mps`` [1/(m/s)] (times v-dot: an addition to sigma)."""
        p, tab = pack(self.tire, self.rig, model=self.model, normal_load_n=self.normal_load_n)
        return float(rate_per_mps(np.array([float(v_mps)]), p, tab)[0])

    def amplitude_sigma_per_s(self, v_mps: float, a_radps: float) -> float | None:
        """sigma(v, A) - sigma(v, 0) [1/s]: the model's nonlinear equations at a frozen drum speed,
        the ring kicked so that its peaks' mean amplitude is ``a_radps`` (the kick rescaled once by
        the first run's amplitude), against the linear sigma there. None where a run fails."""
        from ...models.stability import growth_rate_packed

        if not (a_radps > 0 and np.isfinite(a_radps)):
            return None
        kick, got = float(a_radps), None
        for _ in range(2):
            got = _frozen_growth(self.tire, self.rig, model=self.model, normal_load_n=self.normal_load_n,
                                 v_mps=float(v_mps), kick_radps=kick)
            if got is None or got[1] <= 0:
                return None
            kick *= a_radps / got[1]
        p, tab = pack(self.tire, self.rig, model=self.model, normal_load_n=self.normal_load_n)
        return got[0] - float(growth_rate_packed(np.array([float(v_mps)]), p, tab).sigma_per_s[0])
