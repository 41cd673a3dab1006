"""The model's view of the growth mode, tabulated over drum speed for the estimator: the
frequencies of the oscillatory modes (to place the windows' sinusoids), sigma(v) (a shape the
fit may scale), and what the |omega_r| term does when the ring also drifts (d sigma / d s and
the ring's equilibrium drift per unit speed, see ``rigreplay.models.stability``).

Tables, not callables, so that an estimate can be pickled (batch workers) and is cheap to
evaluate: 60 speeds, geometric from 0.05 m/s, one eigenvalue problem each.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...models import Rig, Tire, pack
from ...models.stability import (abs_slope_sensitivity_packed, growth_rate_packed, mode_frequencies_packed,
                                        ring_equilibrium_slope_packed)


@dataclass(frozen=True)
class ModeModel:
    v_mps: np.ndarray  # increasing
    frequencies_hz: np.ndarray  # (n speeds, m modes), the growth mode first
    sigma_per_s: np.ndarray
    dsigma_dslope_per_s: np.ndarray
    ring_drift_rad_per_mps: np.ndarray  # d theta_r* / dv
    radius_m: float

    def _at(self, table: np.ndarray, v) -> np.ndarray:
        return np.interp(np.asarray(v, float), self.v_mps, table)

    def frequencies(self, v_mps: float) -> np.ndarray:
        return np.array([self._at(self.frequencies_hz[:, j], v_mps) for j in range(self.frequencies_hz.shape[1])])

    def sigma(self, v_mps) -> np.ndarray:
        return self._at(self.sigma_per_s, v_mps)

    def dsigma_dslope(self, v_mps) -> np.ndarray:
        return self._at(self.dsigma_dslope_per_s, v_mps)

    def ring_drift(self, v_mps) -> np.ndarray:
        return self._at(self.ring_drift_rad_per_mps, v_mps)


def mode_model(tire: Tire, rig: Rig, *, model: int | None, normal_load_n: float, v_max_mps: float,
               n: int = 60) -> ModeModel:
    """The model's modes on a geometric speed grid up to 1.1 ``v_max_mps`` at ``normal_load_n``:
    frequencies, growth rate, the friction slope's sensitivity (``ModeModel``)."""
    p, tab = pack(tire, rig, model=model, normal_load_n=normal_load_n)
    v = np.geomspace(0.05, max(1.0, 1.1 * float(v_max_mps)), n)
    return ModeModel(v, mode_frequencies_packed(v, p, tab), growth_rate_packed(v, p, tab).sigma_per_s,
                     abs_slope_sensitivity_packed(v, p, tab), ring_equilibrium_slope_packed(v, p, tab), tire.radius_m)
