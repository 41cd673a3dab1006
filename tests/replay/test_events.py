"""The braking-event masks: the compiled one-pass kernel against numpy's formulation."""
from __future__ import annotations

import numpy as np
import pytest

from rigreplay.replay.analysis.events import _median_step, lock_masks


def _numpy_masks(w, v, brake, n_s, n_c, lock_speed, moving, locked_mean):
    """The masks as numpy writes them (the formulation find_events used before the kernel)."""
    w0 = np.nan_to_num(w)
    w_s = np.convolve(w0, np.ones(n_s) / n_s, mode="same")
    csum = np.concatenate([[0.0], np.cumsum(w0)])
    ahead = np.full(w.size, np.inf)
    ahead[: w.size - n_c] = np.abs(csum[n_c + 1:] - csum[1: w.size - n_c + 1]) / n_c
    candidate = (np.abs(w_s) < lock_speed) & (np.nan_to_num(v) > moving)
    if brake is not None:
        candidate &= brake
    return candidate & (ahead < locked_mean), np.isfinite(ahead) & (ahead > 5 * locked_mean)


@pytest.mark.parametrize("n_s", [1, 2, 4, 7])
@pytest.mark.parametrize("with_brake", [True, False])
def test_lock_masks_equal_numpys(n_s, with_brake):
    rng = np.random.default_rng(n_s)
    n = 20_000
    # a hub that turns, locks (oscillating about zero) and turns again, with NaN gaps
    w = np.where((np.arange(n) // 2000) % 2 == 0, 30.0, 0.0) + rng.normal(0, 0.4, n)
    w[rng.random(n) < 0.01] = np.nan
    v = np.where(rng.random(n) < 0.9, 5.0, 0.01)
    v[rng.random(n) < 0.01] = np.nan
    brake = rng.random(n) < 0.7 if with_brake else None
    args = (n_s, 100, 0.5, 0.5, 1.0)
    locked, spun = lock_masks(w, v, brake if with_brake else np.zeros(1, bool), with_brake, *args)
    ref_locked, ref_spun = _numpy_masks(w, v, brake, *args)
    assert ref_locked.any() and ref_spun.any()
    np.testing.assert_array_equal(locked, ref_locked)
    np.testing.assert_array_equal(spun, ref_spun)


@pytest.mark.parametrize("n", [2, 3, 10, 11])
def test_median_step_is_numpys_median_of_the_steps(n):
    t = np.cumsum(np.random.default_rng(n).exponential(1.0, n))
    assert _median_step(t) == np.median(np.diff(t))
