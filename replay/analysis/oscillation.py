"""The measured torsional oscillation: options and the data objects of the estimate (the
estimator itself is ``estimator.estimate``, in three steps: ``amplitude``, ``growth_fit``,
``vstar``; docs/estimation.md explains the method and the choices).

Statuses (``VStar.status``): ``measured`` (v* with a 95 % interval), ``above`` (sigma > 0 from
the first usable speed: a lower bound), ``below`` (sigma < 0 down to the last usable speed,
which is above the floor: an upper bound), ``not_observable`` (the mode went into the sensor
noise before it could turn, or never stood out of it), ``stable_above_floor`` (sigma < 0,
observed down to the floor speed), ``inconclusive`` (a turn inside the data, but its 95 %
interval is wider than the speeds the event covers), ``nonlinear`` (the oscillation is too large
for the linear growth rate and the nonlinear model could not be fitted to it either).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .result import Method, Status

STATUSES = tuple(str(s) for s in Status)


@dataclass(frozen=True)
class EstimatorOptions:
    """The estimator's options, by step: the amplitude windows, the fit of sigma(v), v* and its
    status, the nonlinear model for large oscillations, and the viewer's band-pass."""
    # local amplitude (amplitude.py)
    periods: float = 2.5  # window length in periods of the growth mode
    step_fraction: float = 0.25  # window step as a fraction of the window
    v_min_mps: float = 0.6  # the lowest drum speed analyzed (below it, the stop's own transient)
    max_slip_ratio: float = 0.4  # R*A / v above this: not a small oscillation any more (assumption)
    large_slip_ratio: float = 1.0  # a large oscillation's windows up to R*A = v (beyond it the ring sticks)
    large_amplitude_error: float = 0.03  # ... and the share of v* their amplitude may cost (assumption, estimator.py)
    # the fit of sigma(v) (growth_fit.py)
    max_degree: int = 3
    model_shape: bool = True  # also try sigma(v) = offset + scale x the model's sigma(v) (+ tilt), by BIC
    amplitude_terms: bool = True  # also try sigma(v) + gamma_1 A (+ gamma_2 A^2), by BIC (growth_fit.py)
    amplitude_min_dchi2: float = 2.0  # ... taken only when they lower the fit's chi-square by this much (and 30 %)
    amplitude_min_swing: float = 0.1  # ... tried only where R A reaches this share of the drum speed
    amplitude_power_sets: tuple = ((1,),)  # the describing-function terms tried: gamma_1 A
    drift_correction: bool = True  # the |omega_r| term's slope when the ring drifts (see growth_fit)
    # what the test's passage adds (passage.py): the rate term, and the model's amplitude term where BIC
    # prefers it. Off: derived and measured (docs/estimation.md), not yet a net gain on every corpus
    passage_terms: bool = False
    passage_amplitude: bool = True
    misfit_floor: float = 0.01  # sd of ln A that no window goes below (model misfit, jitter)
    outlier_sd: float = 6.0  # a window this far off the fit is set aside (at most 10 % of them)
    # v* and its status (vstar.py)
    floor_mps: float = 1.0  # a v* below this is not claimed ("stable above the floor")
    snr_observable: float = 3.0  # fitted A / se at least this: the mode is observable there
    # the hub speed's evidence combined into the ring's amplitude (amplitude.with_hub) where it carries the
    # mode: this many windows with both at 4 se or more, their ratio within this factor of the model's,
    # steady to this (median absolute deviation of its log and phase), and a v* that agrees with the
    # ring's alone (estimator.py)
    joint_hub: bool = True
    hub_min_windows: int = 5
    hub_ratio_factor: float = 2.0
    hub_ratio_mad: float = 0.25
    shape_averaging: bool = True  # v* and its sd averaged over the candidate shapes of sigma(v) (vstar.averaged)
    model_error_mps: float = 0.06  # added in quadrature to the interval's sd (calibrated on bench_vstar.py)
    # v* measured corrected for the test's passage through it (passage_correction.py), the amplitude
    # term's size times passage_structural in the interval (assumption: another friction law may shift
    # v* as much, either way). Off: on the seed study it halves a LuGre tire's bias and doubles another
    # law's (docs/estimation.md)
    passage_correction: bool = False
    passage_structural: float = 1.0
    # large oscillations: the nonlinear model itself (nonlinear.py)
    large_share: float = 0.5  # the nonlinear estimate when this share of the observable windows is beyond max_slip_ratio
    clear_anr: float = 10.0  # ... or when the linear one finds nothing although the mode stands this far out of the noise
    nonlinear_misfit: float = 0.05  # sd of ln A the nonlinear model's prediction leaves besides the noise
    nonlinear_ct_range: float = 4.0  # C_T fitted within [1/x, x] of the tire file's
    # display only: the band-pass drawn in the viewer
    rel_band: float = 0.35
    order: int = 4


@dataclass(frozen=True)
class Oscillation:
    """What the viewer draws: the band-passed ring speed and the measured amplitude."""
    t_s: np.ndarray
    band_radps: np.ndarray
    envelope_radps: np.ndarray  # the local amplitude, interpolated on t_s (NaN outside the windows)
    frequency_hz: float


@dataclass(frozen=True)
class AmplitudeSeries:
    """Step 1's output: the growth mode's local amplitude and its se per window, with the
    window's time, drum speed and mode frequency, and whether the fit uses it."""
    t_s: np.ndarray  # window centres
    v_mps: np.ndarray  # drum speed there
    amplitude_radps: np.ndarray
    amplitude_se_radps: np.ndarray
    frequency_hz: np.ndarray  # of the growth mode, after the data's correction
    used: np.ndarray  # bool: inside the linear regime (used by the fit)

    def subset(self, mask: np.ndarray) -> "AmplitudeSeries":
        """The windows ``mask`` selects (a mask or indices over the windows)."""
        return AmplitudeSeries(self.t_s[mask], self.v_mps[mask], self.amplitude_radps[mask],
                               self.amplitude_se_radps[mask], self.frequency_hz[mask], self.used[mask])


EMPTY_AMPLITUDE = AmplitudeSeries(*(np.zeros(0),) * 5, np.zeros(0, bool))


@dataclass(frozen=True)
class GrowthSeries:
    """The fitted growth rate sigma(v) and its se at each window's time and drum speed."""
    t_s: np.ndarray
    v_mps: np.ndarray
    sigma_per_s: np.ndarray  # the fitted sigma(v) at the window's speed
    sigma_se_per_s: np.ndarray


EMPTY_GROWTH = GrowthSeries(*(np.zeros(0),) * 4)


@dataclass(frozen=True)
class VStar:
    """v* from the data: its value and 95 % interval, or a bound, with the status (module doc), what
    the data show in words and the method."""
    v_star_mps: float | None
    ci_mps: tuple[float, float] | None
    reason: str  # what the data show, in words
    status: Status = Status.NOT_OBSERVABLE
    bound_mps: float | None = None  # above: v* >= bound; below: v* <= bound
    amplitude_to_noise: float | None = None  # not_observable: the mode's amplitude / noise where it was lost
    method: Method = Method.LINEAR
    # the recording's roles the estimate read the mode from: the ring's speed, and the hub's where its
    # evidence was combined in (amplitude.with_hub, which assumes the model's mode shape)
    measured_from: tuple[str, ...] = ("ring_speed_radps",)

    def __post_init__(self):  # the estimators name statuses and methods by their values
        object.__setattr__(self, "status", Status(self.status))
        object.__setattr__(self, "method", Method(self.method))


def uniform(t_s: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """On a uniform grid at the sample period (jitter and single dropped frames interpolated;
    NaNs bridged). The period is the mean of the steps near their median, not the median itself:
    stamps rounded to 1 us with some jitter have a median step up to 1 us off the period, and a
    grid that slips through the samples interpolates between neighbours, averaging their noise
    away (down to half its variance half-way between them): the noise, and so every window's
    standard error, came out too small and varied along the event."""
    t_s = np.asarray(t_s, float)
    d = np.diff(t_s)
    med = float(np.median(d))
    near = d[(d > 0.5 * med) & (d < 1.5 * med)]
    dt = float(np.mean(near)) if near.size else med
    grid = t_s[0] + dt * np.arange(int(np.floor((t_s[-1] - t_s[0]) / dt)) + 1)
    ok = np.isfinite(x)
    return grid, np.interp(grid, t_s[ok], np.asarray(x, float)[ok])


def band_pass(t_s: np.ndarray, x: np.ndarray, frequency_hz: float, opt: EstimatorOptions) -> tuple[np.ndarray, np.ndarray]:
    """The ring speed band-passed around the mode, for display (the estimate does not use it)."""
    from scipy import signal
    t, x = uniform(t_s, x)
    fs = 1.0 / float(t[1] - t[0]) if t.size > 1 else 1.0
    lo, hi = frequency_hz * (1 - opt.rel_band), min(frequency_hz * (1 + opt.rel_band), 0.45 * fs)
    if t.size < 30 or not lo < hi:
        return t, np.full(t.size, np.nan)
    sos = signal.butter(opt.order, [lo, hi], btype="band", fs=fs, output="sos")
    x = x - np.mean(x)
    y = signal.sosfiltfilt(sos, x, padlen=min(3 * (2 * len(sos) + 1), x.size - 1))
    return t, y
