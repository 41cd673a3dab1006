"""The model's view of the growth mode, tabulated over drum speed for the estimator: the
frequencies of the oscillatory modes (to place the windows' sinusoids), sigma(v) (a shape the
fit may scale), and what the |omega_r| term does when the ring also drifts (d sigma / d s and
the ring's equilibrium drift per unit speed, see ``rigreplay.models.stability``).

Tables, not callables, so that an estimate can be pickled (batch workers) and is cheap to
evaluate: 60 speeds, geometric from 0.05 m/s, one eigenvalue problem each.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ...models import Rig, Tire, pack
from ...models.stability import (abs_slope_sensitivity_packed, growth_rate_packed, mode_frequencies_packed,
                                        ring_equilibrium_slope_packed)

if TYPE_CHECKING:
    from .passage import PassageModel


@dataclass(frozen=True)
class ModeModel:
    """The model's modes tabulated over drum speed (``mode_model``): frequencies, sigma(v),
    d sigma / d s and the ring's drift per unit speed, interpolated at any v."""
    v_mps: np.ndarray  # increasing
    frequencies_hz: np.ndarray  # (n speeds, m modes), the growth mode first
    sigma_per_s: np.ndarray
    dsigma_dslope_per_s: np.ndarray
    ring_drift_rad_per_mps: np.ndarray  # d theta_r* / dv
    radius_m: float
    # what a test's passage adds to sigma (passage.py): the rate term's bracket [1/(m/s)], times v-dot,
    # and the amplitude term gamma [1/s per rad/s], times the amplitude; zeros: not computed
    rate_per_mps: np.ndarray | None = None
    gamma_per_s_per_radps: np.ndarray | None = None
    # |u_w / u_r| of the growth mode: the hub's oscillation per unit of the ring's (None: a rigid suspension)
    hub_ratio_table: np.ndarray | None = None
    # the tire file's model itself, for the passage correction at the v* measured (passage_correction.py)
    passage: "PassageModel | None" = None

    def _at(self, table: np.ndarray, v) -> np.ndarray:
        return np.interp(np.asarray(v, float), self.v_mps, table)

    def frequencies(self, v_mps: float) -> np.ndarray:
        """The oscillatory modes' frequencies [Hz] at one speed ``v_mps``, the growth mode first."""
        return np.array([self._at(self.frequencies_hz[:, j], v_mps) for j in range(self.frequencies_hz.shape[1])])

    def sigma(self, v_mps) -> np.ndarray:
        """The model's growth rate sigma(v) [1/s] at ``v_mps``."""
        return self._at(self.sigma_per_s, v_mps)

    def dsigma_dslope(self, v_mps) -> np.ndarray:
        """d sigma / d s [1/s] at ``v_mps``: the growth rate's change per unit slope s of the
        |omega_r| term."""
        return self._at(self.dsigma_dslope_per_s, v_mps)

    def ring_drift(self, v_mps) -> np.ndarray:
        """d theta_r* / dv [rad per m/s] at ``v_mps``: times the drum's v-dot, the locked ring's
        drift omega_bar."""
        return self._at(self.ring_drift_rad_per_mps, v_mps)

    def rate(self, v_mps) -> np.ndarray:
        """The rate term's bracket at v [1/(m/s)] (0 where not computed)."""
        return self._at(self.rate_per_mps, v_mps) if self.rate_per_mps is not None else np.zeros(np.shape(v_mps))

    def hub_ratio(self, v_mps) -> np.ndarray | None:
        """The growth mode's hub-to-ring speed amplitude ratio at v (None: the hub does not carry it)."""
        return None if self.hub_ratio_table is None else self._at(self.hub_ratio_table, v_mps)

    def gamma(self, v_mps) -> np.ndarray:
        """The amplitude term's gamma at v [1/s per rad/s] (0 where not computed)."""
        if self.gamma_per_s_per_radps is None:
            return np.zeros(np.shape(v_mps))
        return self._at(self.gamma_per_s_per_radps, v_mps)


def mode_model(tire: Tire, rig: Rig, *, model: int | None, normal_load_n: float, v_max_mps: float,
               n: int = 60, passage: bool = False) -> ModeModel:
    """The model's modes on a geometric speed grid up to 1.1 ``v_max_mps`` at ``normal_load_n``:
    frequencies, growth rate, the friction slope's sensitivity, and (``passage``) what a test's
    passage through the speeds adds to sigma (``ModeModel``, passage.py)."""
    from .passage import PassageModel, gamma_per_s_per_radps, hub_ratio, rate_per_mps

    p, tab = pack(tire, rig, model=model, normal_load_n=normal_load_n)
    v = np.geomspace(0.05, max(1.0, 1.1 * float(v_max_mps)), n)
    sigma = growth_rate_packed(v, p, tab).sigma_per_s
    rate = gamma = None
    if passage:
        rate = rate_per_mps(v, p, tab)
        gamma = gamma_per_s_per_radps(tire, rig, model=model, normal_load_n=normal_load_n, v_mps=v, sigma_per_s=sigma)
    return ModeModel(v, mode_frequencies_packed(v, p, tab), sigma, abs_slope_sensitivity_packed(v, p, tab),
                     ring_equilibrium_slope_packed(v, p, tab), tire.radius_m, rate, gamma, hub_ratio(v, p, tab),
                     PassageModel(tire, rig, model, float(normal_load_n)))
