"""The estimator's resampling onto a uniform grid (analysis/oscillation.uniform) keeps the noise it
resamples: a grid that slips through the samples interpolates between neighbours and averages
their noise away (to 1 - 2u + 2u^2 of its variance at a fraction u between them; 2/3 on average)."""
from __future__ import annotations

import numpy as np

from rigreplay.replay.analysis.oscillation import uniform


def test_stamps_rounded_to_microseconds_keep_their_noise():
    """A 1.0004 ms period stamped to 1 us: the steps are 1.000 or 1.001 ms, their median one of
    those, 0.4 us off, and a grid on it slips two samples over 5000."""
    rng = np.random.default_rng(0)
    t = np.round(1.0004e-3 * np.arange(5000), 6)
    x = rng.normal(0.0, 1.0, t.size)
    grid, xu = uniform(t, x)
    assert abs(np.median(np.diff(t)) - 1.0004e-3) > 3e-7  # the median step is not the period
    assert abs(np.diff(grid)[0] - 1.0004e-3) < 1e-8
    assert np.var(xu) > 0.97  # u stays within the rounding (0.5 us of 1 ms): var >= 1 - 2u ~ 0.999


def test_a_lost_frame_does_not_move_the_grid():
    t = 1e-3 * np.delete(np.arange(3000), [500, 1700])  # two frames lost: steps of 2 ms
    grid, xu = uniform(t, np.sin(2 * np.pi * 25 * t))
    assert abs(np.diff(grid)[0] - 1e-3) < 1e-12
    np.testing.assert_allclose(xu, np.sin(2 * np.pi * 25 * grid), atol=0.01)  # the lost samples bridged
