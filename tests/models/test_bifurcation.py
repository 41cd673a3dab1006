"""The paper's findings (docs/model.md, "What the paper reports"), and the two crossing routes agreeing."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from rigreplay.models import crossings, sweep, with_value
from rigreplay.models.bifurcation import crossings_many, v_star_of
from rigreplay.models.system import pack


def test_rigid_suspension_v_star_rises_slightly_with_kt(tire2, rigid_rig):
    s = sweep(tire2, rigid_rig, {"kt_nm_per_rad": np.array([4000.0, 10000.0, 25000.0, 50000.0])})
    v = s.v_star_mps
    assert np.all(np.diff(v) > 0)
    assert 0.2 <= v[-1] - v[0] <= 0.6  # paper: "only about 0.4 m/s" over 4000 -> 50000


def test_compliant_suspension_v_star_falls_strongly_with_kt(tire2, rig):
    v = sweep(tire2, rig, {"kt_nm_per_rad": np.array([4000.0, 10000.0, 25000.0, 50000.0])}).v_star_mps
    assert np.all(np.diff(v) < 0)
    assert v[0] - v[-1] > 5.0


def test_tire1_on_compliant_rig_has_no_crossing_above_1_mps(tire1, rig):
    c = crossings(tire1, rig)
    assert c.crossings_mps and all(x < 1.0 for x in c.crossings_mps)


def test_tire2_nonlinear_table_has_v_star_between_3_and_5_5(tire2, rig):
    c = crossings(tire2, rig)
    assert 3.0 <= c.v_star_mps <= 5.5
    assert 10 < c.frequency_at_v_star_hz < 30


@pytest.mark.parametrize("model", [3, 5])
def test_no_stribeck_slope_means_no_crossing(tire2, rig, model):
    flat = dataclasses.replace(tire2, mu_s=0.8, mu_c=0.8)
    c = crossings(flat, rig, model=model)
    assert c.crossings_mps == () and c.v_star_mps is None


def test_figure_5_trends_on_a_coarse_grid(tire2, rig):
    kt = np.array([4000.0, 10000.0, 25000.0, 50000.0])
    kst = np.array([2000.0, 10000.0, 30000.0, 100000.0, 300000.0])
    v = sweep(tire2, rig, {"kt_nm_per_rad": kt, "kst_nm_per_rad": kst}).v_star_mps  # [kt, kst]
    # to minimise v*: high K_T, low K_ST
    assert np.unravel_index(np.argmin(v), v.shape) == (kt.size - 1, 0)
    # at low K_ST, v* falls as K_T grows; at high K_ST that trend reverses
    assert np.all(np.diff(v[:, 0]) < 0)
    assert np.all(np.diff(v[:, -1]) > 0)
    # at high K_T, v* grows with K_ST
    assert np.all(np.diff(v[-1, :]) > 0)
    # at low K_T, v* plateaus beyond some K_ST: the rise happens early, then it levels off
    rise = v[0, 2] - v[0, 0]
    assert rise > 5.0 and np.ptp(v[0, 2:]) < 0.2 * rise


def test_compiled_route_matches_eigenvalue_route_on_random_parameters(tire2, rig):
    rng = np.random.default_rng(7)
    rows, refs = [], []
    for _ in range(25):
        t, r = with_value(tire2, rig, "kt_nm_per_rad", rng.uniform(3000, 60000))
        t, r = with_value(t, r, "kst_nm_per_rad", rng.uniform(2000, 100000))
        t, r = with_value(t, r, "ct_nms_per_rad", rng.uniform(0.5, 3.0))
        t, r = with_value(t, r, "normal_load_n", rng.uniform(1500, 3000))
        model = int(rng.choice([3, 5]))
        p, tab = pack(t, r, model=model)
        rows.append(p)
        refs.append(crossings(t, r, model=model).crossings_mps)
    cr, d = crossings_many(np.array(rows), tab)
    for row, ref in zip(cr, refs, strict=True):
        got = row[np.isfinite(row)]
        np.testing.assert_allclose(got, ref, atol=1e-6)
    assert np.isfinite(v_star_of(cr, d)).sum() > 10
