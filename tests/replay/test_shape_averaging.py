"""v* averaged over the candidate shapes of sigma(v) (issue #41 item 1: a change of shape the
data cannot rule out is inside the interval): ``vstar.averaged`` against the closed form of two
straight lines in ln v, whose turns and delta-method sds are known exactly."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from rigreplay.replay.analysis.growth_fit import Basis, GrowthFit
from rigreplay.replay.analysis.vstar import averaged

LINE = Basis("a polynomial of degree 1 in ln v", 1, 0.0, 1.0)  # sigma = b0 + b1 ln v
COV = np.diag([0.0, 0.02 ** 2, 0.03 ** 2])  # of (c, b0, b1)


def _line(b0: float, b1: float) -> GrowthFit:
    return GrowthFit(np.array([0.0, b0, b1]), COV, LINE, np.zeros(3), 1.0, np.ones(3, bool), np.zeros(3))


def _closed_form(b0: float, b1: float) -> tuple[float, float]:
    """The turn v = exp(-b0/b1) and its sd se(sigma(v)) / |d sigma/dv| (se from COV, slope b1 / v)."""
    v = float(np.exp(-b0 / b1))
    phi = np.array([1.0, np.log(v)])
    se = float(np.sqrt(phi @ COV[1:, 1:] @ phi))
    return v, se / abs(b1 / v)


def test_two_shapes_give_the_bic_weighted_mean_and_the_unconditional_variance():
    a, b = _line(1.0, -1.0), _line(1.1, -1.0)
    best = dataclasses.replace(a, candidates=((10.0, a), (11.0, b)))
    (va, sa), (vb, sb) = _closed_form(1.0, -1.0), _closed_form(1.1, -1.0)
    w = np.array([1.0, np.exp(-0.5)])
    w /= w.sum()
    mean = w[0] * va + w[1] * vb
    sd = np.sqrt(w[0] * (sa ** 2 + (va - mean) ** 2) + w[1] * (sb ** 2 + (vb - mean) ** 2))
    got = averaged(best, va, sa, 1.0, 6.0)
    assert got[2] == 2
    assert got[0] == pytest.approx(mean, rel=1e-6) and got[1] == pytest.approx(sd, rel=1e-4)
    assert got[1] > sa  # the other shape's turn widens the interval


def test_a_shape_without_a_turn_or_without_weight_is_left_out():
    a = _line(1.0, -1.0)
    flat = _line(-0.5, 0.0)  # sigma < 0 everywhere: no turn
    far = _line(1.1, -1.0)
    va, sa = _closed_form(1.0, -1.0)
    assert averaged(dataclasses.replace(a, candidates=((10.0, a), (10.0, flat))), va, sa, 1.0, 6.0) == (va, sa, 1)
    # 40 BIC units worse: a weight of e^-20, below what is worth searching
    assert averaged(dataclasses.replace(a, candidates=((10.0, a), (50.0, far))), va, sa, 1.0, 6.0) == (va, sa, 1)
    assert averaged(a, va, sa, 1.0, 6.0) == (va, sa, 1)  # no candidates: the fit's own
