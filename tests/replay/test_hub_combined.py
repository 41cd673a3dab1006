"""The hub speed's evidence combined into the ring's amplitude (issue #41 item 3;
``amplitude.with_hub``): on synthetic signals of one decaying mode, the combined amplitude is
unbiased, its se shrinks by the closed form of two independent measurements weighted by their
noise, and a hub that does not carry the mode (noise alone, a toothed hub reading zero) is not
used."""
from __future__ import annotations

import numpy as np
import pytest

from rigreplay.models import load_rig, load_tire
from rigreplay.replay.analysis.amplitude import local_amplitude, with_hub
from rigreplay.replay.analysis.mode_model import mode_model
from rigreplay.replay.analysis.oscillation import EstimatorOptions

from ..conftest import SAMPLES

OPT = EstimatorOptions()
RING_NOISE, HUB_NOISE, GAIN, LAG = 0.05, 0.02, 0.8, 0.3  # rad/s, rad/s, the hub sensor's gain and phase


@pytest.fixture(scope="module")
def mode():
    mm = mode_model(load_tire(SAMPLES / "tires/tire2.toml"), load_rig(SAMPLES / "rig.toml"), model=None,
                    normal_load_n=2100.0, v_max_mps=8.0)
    t = np.arange(0.0, 2.0, 1e-3)
    v = 6.0 - 2.0 * t
    f = np.array([mm.frequencies(x)[0] for x in v])
    phase = 2 * np.pi * np.concatenate([[0.0], np.cumsum(0.5 * (f[1:] + f[:-1]) * np.diff(t))])
    amp = 0.5 * np.exp(-0.5 * t)
    return mm, t, v, phase, amp


def _signals(mode, seed=0):
    mm, t, v, phase, amp = mode
    rng = np.random.default_rng(seed)
    ring = amp * np.cos(phase) + RING_NOISE * rng.standard_normal(t.size)
    hub = GAIN * mm.hub_ratio(v) * amp * np.cos(phase - LAG) + HUB_NOISE * rng.standard_normal(t.size)
    return ring, hub


def test_the_combined_amplitude_is_unbiased_and_as_precise_as_two_measurements_allow(mode):
    mm, t, v, _, amp = mode
    ring, hub = _signals(mode)
    a = local_amplitude(t, ring, t, v, mm, OPT)
    both = with_hub(t, ring, hub, a, mm, OPT)
    assert both is not None
    # the hub's noise on the ring's scale is HUB_NOISE / (GAIN rho): the two weighted by 1/variance
    rho = mm.hub_ratio(a.v_mps)
    want = 1.0 / np.sqrt(1.0 + (RING_NOISE * GAIN * rho / HUB_NOISE) ** 2)
    np.testing.assert_allclose(both.amplitude_se_radps / a.amplitude_se_radps, want, rtol=0.15)
    truth = np.interp(a.t_s, t, amp)
    z = (both.amplitude_radps - truth) / both.amplitude_se_radps
    assert abs(np.mean(z)) < 0.5 and 0.6 < np.sqrt(np.mean(z ** 2)) < 1.6


def test_a_hub_that_does_not_carry_the_mode_is_not_used(mode):
    mm, t, v, _, _ = mode
    ring, _ = _signals(mode, seed=1)
    a = local_amplitude(t, ring, t, v, mm, OPT)
    rng = np.random.default_rng(2)
    assert with_hub(t, ring, HUB_NOISE * rng.standard_normal(t.size), a, mm, OPT) is None  # noise alone
    assert with_hub(t, ring, np.zeros(t.size), a, mm, OPT) is None  # a toothed hub at rest: no tooth passes
    rigid = mode_model(load_tire(SAMPLES / "tires/tire2.toml"), load_rig(SAMPLES / "rig.toml"), model=3,
                       normal_load_n=2100.0, v_max_mps=8.0)
    assert rigid.hub_ratio_table is None


def test_the_result_names_the_signals_it_was_measured_from(mode):
    """A typed field says whether the hub's evidence went into v* (and so the model's mode shape,
    an assumption), beside the note: the ring alone where the hub is noise or the rig is rigid."""
    from rigreplay.replay.analysis.estimator import estimate

    mm, t, v, _, _ = mode
    ring, hub = _signals(mode, seed=3)
    both = estimate(t, ring, t, v, mm, OPT, hub_radps=hub).v_star
    assert both.measured_from == ("ring_speed_radps", "wheel_speed_radps") and "hub speed's evidence" in both.reason
    rng = np.random.default_rng(4)
    alone = estimate(t, ring, t, v, mm, OPT, hub_radps=HUB_NOISE * rng.standard_normal(t.size)).v_star
    assert alone.measured_from == ("ring_speed_radps",) and "hub" not in alone.reason
    assert estimate(t, ring, t, v, mm, OPT).v_star.measured_from == ("ring_speed_radps",)


def test_a_flat_ring_signal_is_not_observable_without_a_numpy_warning(mode):
    """A ring channel that reads exactly zero (a toothed sensor at rest; a swapped channel): windows
    without residuals, amplitude to noise 0, said in words (pytest turns any RuntimeWarning into a failure)."""
    from rigreplay.replay.analysis.estimator import estimate

    mm, t, v, _, _ = mode
    vs = estimate(t, np.zeros(t.size), t, v, mm, OPT).v_star
    assert vs.status == "not_observable" and vs.amplitude_to_noise == 0.0
