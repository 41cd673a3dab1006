"""v*'s uncertainty from a fitted tire file's covariance (models/uncertainty.py)."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from rigreplay.models import crossings
from rigreplay.models.errors import ParameterError
from rigreplay.models.params import ParameterCovariance, tire_from_dict
from rigreplay.models.uncertainty import perturbed, scaled_stiffness, v_star_sd_from_parameters


def test_scaled_stiffness_scales_the_table_and_the_constant(tire2):
    s = scaled_stiffness(tire2, 1.25)
    assert s.kt_table.tangent_nm_per_rad[0] == pytest.approx(1.25 * tire2.kt_table.tangent_nm_per_rad[0])
    assert s.tangent_stiffness_nm_per_rad(0.06) == pytest.approx(1.25 * tire2.tangent_stiffness_nm_per_rad(0.06))
    c = dataclasses.replace(tire2, kt_table=None, kt_nm_per_rad=9000.0)
    assert scaled_stiffness(c, 0.5).kt_nm_per_rad == 4500.0


def test_the_delta_method_matches_monte_carlo(tire2, rig):
    """Sampled parameters (an independent route: no gradient) give v*'s spread; the delta method's
    sd agrees within the sampling error of 60 draws (~10 %) plus curvature."""
    names = ("mu_s", "ct_nms_per_rad", "kt_factor")
    sd = np.array([0.004, 0.05, 0.01])
    corr = np.array([[1.0, 0.3, 0.0], [0.3, 1.0, -0.4], [0.0, -0.4, 1.0]])
    cov = corr * np.outer(sd, sd)
    tire = dataclasses.replace(tire2, uncertainty=ParameterCovariance(names, tuple(map(tuple, cov))))
    v0 = crossings(tire, rig).v_star_mps
    got = v_star_sd_from_parameters(tire, rig, v0)
    rng = np.random.default_rng(3)
    draws = []
    for x in rng.multivariate_normal(np.zeros(3), cov, size=60):
        t = tire
        for name, d in zip(names, x, strict=True):
            t = perturbed(t, name, float(d))
        draws.append(crossings(t, rig).v_star_mps)
    mc = float(np.std(draws, ddof=1))
    assert got == pytest.approx(mc, rel=0.3)
    assert got > 0.01  # not a degenerate zero


def test_no_covariance_means_no_parameter_interval(tire2, rig):
    assert v_star_sd_from_parameters(tire2, rig, 4.7) is None


@pytest.mark.parametrize("bad, why", [
    ({"parameters": ["mu_s"], "covariance": [[1e-4, 0.0]]}, "1 x 1"),
    ({"parameters": ["kst_nm_per_rad"], "covariance": [[1.0]]}, "unknown parameter"),
    ({"parameters": ["mu_s"], "covariance": [[-1.0]]}, "non-negative"),
    ({"parameters": ["mu_s"]}, "needs parameters"),
])
def test_a_malformed_uncertainty_table_is_a_parameter_error(bad, why):
    doc = {"name": "t", "ct_nms_per_rad": 1.5, "jr_kgm2": 0.4, "radius_m": 0.27, "patch_length_m": 0.2,
           "sigma0_per_m": 623.0, "sigma1_s_per_m": 1.72, "sigma2_s_per_m": 0.0, "mu_s": 1.0, "mu_c": 0.6,
           "vs_mps": 10.0, "alpha": 0.75, "kt_nm_per_rad": 9000.0, "uncertainty": bad}
    with pytest.raises(ParameterError, match=why):
        tire_from_dict(doc)
