"""The compiled equations against docs/model.md restated independently, and the analytic Jacobian
against central finite differences at many random states."""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad

from rigreplay.models import Drive, pack
from rigreplay.models import kernel as k


def model_md_rhs(y, tire, rig, *, compliant, drum, fz):
    """docs/model.md's equations, written out again by hand (scalars, plain math)."""
    th_r, w_r, z, th_w, w_w, v = y
    if not compliant:
        th_w = w_w = 0.0
    R = tire.radius_m
    v_r = v - R * w_r
    g = tire.mu_c + (tire.mu_s - tire.mu_c) * math.exp(-abs(v_r / tire.vs_mps) ** tire.alpha)
    zdot = v_r - tire.sigma0_per_m * abs(v_r) * z / g - tire.kappa_per_m * R * abs(w_r) * z
    mu = tire.sigma0_per_m * z + tire.sigma1_s_per_m * zdot + tire.sigma2_s_per_m * v_r
    d = th_r - th_w
    if tire.kt_table is None:
        tt = tire.kt_nm_per_rad * d
    else:
        tt = math.copysign(quad(tire.tangent_stiffness_nm_per_rad, 0, abs(d), points=tire.kt_table.deflection_rad, limit=200)[0], d)
    wr_dot = (fz * R * mu - tt - tire.ct_nms_per_rad * (w_r - w_w)) / tire.jr_kgm2
    if compliant:
        ww_dot = (tt + tire.ct_nms_per_rad * (w_r - w_w) - rig.kst_nm_per_rad * th_w - rig.cst_nms_per_rad * w_w) / rig.jw_kgm2
        thw_dot = w_w
    else:
        ww_dot = thw_dot = 0.0
    v_dot = -mu * fz / rig.drum_mass_kg if drum == "coupled" else 0.0
    return np.array([w_r, wr_dot, zdot, thw_dot, ww_dot, v_dot])


def random_states(n, seed):
    rng = np.random.default_rng(seed)
    y = np.column_stack([
        rng.uniform(-0.2, 0.2, n), rng.uniform(-30, 30, n), rng.uniform(-3e-3, 3e-3, n),
        rng.uniform(-0.05, 0.05, n), rng.uniform(-20, 20, n), rng.uniform(0.0, 15.0, n),
    ])
    return y


CASES = [(compliant, drum, table) for compliant in (False, True) for drum in ("frozen", "coupled") for table in (False, True)]


@pytest.mark.parametrize("compliant, drum, table", CASES)
def test_rhs_matches_model_md(tire1, tire2, rig, compliant, drum, table):
    tire = tire2 if table else tire1
    p, tab = pack(tire, rig, model=5 if compliant else 3, drum=drum)
    out = np.zeros(6)
    for y in random_states(50, 1):
        k.rhs(0.0, y, p, tab, out)
        ref = model_md_rhs(y, tire, rig, compliant=compliant, drum=drum, fz=rig.normal_load_n)
        np.testing.assert_allclose(out, ref, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("compliant, drum, table", CASES + [("free", "coupled", True)])
def test_jacobian_matches_finite_differences(tire1, tire2, rig, compliant, drum, table):
    tire = tire2 if table else tire1
    p, tab = pack(tire, rig, model=5 if compliant else 3, drum=drum)
    if compliant == "free":  # the simulator's rolling hub with the brake ramp acting
        p[k.SUSP], p[k.TB_T0], p[k.TB_RATE], p[k.TB_MAX], p[k.W_EPS] = k.SUSP_FREE, -1.0, 1000.0, 1500.0, 5.0
    jac = np.zeros((6, 6))
    fp, fm = np.zeros(6), np.zeros(6)
    scale = np.array([1e-7, 1e-5, 1e-9, 1e-7, 1e-5, 1e-6])
    checked = 0
    for y in random_states(300, 2):
        v_r = y[5] - tire.radius_m * y[1]
        # stay off the kinks (|v_r|, |omega_r|, table nodes) by more than the FD step
        if abs(v_r) < 1e-3 or abs(y[1]) < 1e-3:
            continue
        k.jacobian(0.0, y, p, tab, jac)
        fd = np.zeros((6, 6))
        for j in range(6):
            e = np.zeros(6)
            e[j] = scale[j]
            k.rhs(0.0, y + e, p, tab, fp)
            k.rhs(0.0, y - e, p, tab, fm)
            fd[:, j] = (fp - fm) / (2 * scale[j])
        # central differences err by O(step^2 f'''): a relative 1e-5 of the row's size
        row = np.abs(fd).max(axis=1, keepdims=True) + 1e-12
        np.testing.assert_allclose(jac / row, fd / row, atol=2e-5)
        checked += 1
    assert checked > 200


def test_driven_mode_takes_speed_and_load_from_the_drive(tire1, rig):
    drive = Drive(np.array([0.0, 1.0, 2.0]), np.array([10.0, 6.0, 0.0]), np.array([2000.0, 2100.0, 2300.0]))
    p, tab = pack(tire1, rig, drum="driven", drive=drive)
    assert k.forcing(0.5, np.zeros(6), p, tab) == pytest.approx((8.0, -4.0, 2050.0))
    assert k.forcing(1.5, np.zeros(6), p, tab) == pytest.approx((3.0, -6.0, 2200.0))


def test_sidewall_table_torque_is_the_integral_and_inverts(tire2):
    _, tab = pack(tire2, __import__("rigreplay.models", fromlist=["Rig"]).Rig("r", "rigid", 400.0, 2100.0))
    for d in np.linspace(-0.3, 0.3, 61):
        torque, tangent = k.sidewall(d, np.nan, *tab[:3])
        ref = math.copysign(quad(tire2.tangent_stiffness_nm_per_rad, 0, abs(d), points=tire2.kt_table.deflection_rad, limit=200)[0], d)
        assert torque == pytest.approx(ref, rel=1e-9, abs=1e-9)
        assert tangent == pytest.approx(tire2.tangent_stiffness_nm_per_rad(d), rel=1e-12)
        assert k.sidewall_inverse(torque, np.nan, *tab[:3]) == pytest.approx(d, abs=1e-12)


@pytest.mark.parametrize("model", [3, 5])
@pytest.mark.parametrize("v", [0.5, 4.0, 12.0])
def test_equilibrium_is_a_rest_point(tire2, rig, model, v):
    p, tab = pack(tire2, rig, model=model, drum="frozen")
    y = np.zeros(6)
    k.equilibrium(v, p, tab, y)
    out = np.zeros(6)
    k.rhs(0.0, y, p, tab, out)
    np.testing.assert_allclose(out, 0.0, atol=1e-9)
    assert y[k.Z] == pytest.approx(k.stribeck(v, tire2.mu_s, tire2.mu_c, tire2.vs_mps, tire2.alpha) / tire2.sigma0_per_m)
