"""bench/indep_sim.py, the independent log generator: its truth (Jacobian, σ(v), v*) against a
criterion and a simulation that share nothing with the Jacobian, its simulation's equations against
the truth's, and its logs decoded back with cantools."""
from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import brentq
from scipy.signal import find_peaks

BENCH = Path(__file__).resolve().parents[2] / "bench"
sys.path.insert(0, str(BENCH))

import indep_sim as sim  # noqa: E402


def _quasi_static_vstar(p) -> float:
    """MODEL.md's quasi-static criterion: the rigid ring is unstable where −g'(v) R² F_z > C_T."""
    def slope(v):
        x = (v / p.vs) ** p.alpha
        return -(p.mus - p.muc) * p.alpha / v * x * math.exp(-x)

    return brentq(lambda v: -slope(v) * p.R**2 * p.Fz - p.CT, 0.1, 30.0)


# (quasi-static case: K_T, C_T, F_z of a rigid rig with stiff bristles), (the 5-state model's v* by another
# independent simulator: ../shared/foreign_logs f1, f4, f6, f7's parameters and truth)
REFERENCES = [((20000.0, 1.5, 2100.0), (dict(KT=7000.0, CT=1.4), 6.624)),
              ((50000.0, 2.0, 2100.0), (dict(KT=20000.0, CT=1.3), 2.079)),
              ((8000.0, 1.0, 3000.0), (dict(KT=6500.0, CT=1.5, Fz=3200.0), 11.002)),
              ((30000.0, 2.5, 1800.0), (dict(KT=30000.0, CT=1.2, mus=1.1, muc=0.75), 1.025))]


@pytest.mark.parametrize("quasi_static,foreign_truth", REFERENCES)
def test_vstar_meets_the_quasi_static_criterion_and_the_foreign_corpus(quasi_static, foreign_truth):
    kt, ct, fz = quasi_static
    p = sim.Params(KT=kt, CT=ct, Fz=fz, s0=1e7, s1=0.0, suspension="rigid")
    vstar = sim.crossings(p, lo=1.0, hi=25.0, dv=0.05)[1]
    assert vstar is not None
    assert vstar == pytest.approx(_quasi_static_vstar(p), rel=0.02)
    kw, want = foreign_truth
    assert sim.crossings(sim.Params(**kw), lo=0.5, hi=15.0, dv=0.05)[1] == pytest.approx(want, abs=0.002)
    # no Stribeck slope, no instability (MODEL.md, result 6)
    assert sim.crossings(sim.Params(KT=kt, CT=ct, mus=0.8, muc=0.8), lo=0.5, hi=25.0, dv=0.25) == ([], None)


@pytest.mark.parametrize("v", [3.0, 8.0])
def test_growth_rate_is_the_nonlinear_models_envelope_at_a_frozen_speed(v):
    """The Jacobian's max Re λ against the envelope of the full nonlinear model (the |ω_r| term as
    it is) from a tiny perturbation: growing below v* (4.46 m/s here), decaying above."""
    p = sim.Params(KT=10000.0, CT=1.5)
    sigma, freq = sim.growth(v, p)
    assert abs(sigma) > 0.5 and 10 < freq < 25
    t, wr = sim.simulate_frozen(p, v, 2.0)
    for sign in (1, -1):
        i, _ = find_peaks(sign * wr)
        keep = t[i] > 0.3  # the faster-decaying modes gone
        rate = np.polyfit(t[i][keep], np.log(sign * wr[i][keep]), 1)[0]
        assert rate == pytest.approx(sigma, rel=0.05, abs=0.02)
    peaks = t[find_peaks(wr)[0]]
    assert 1 / np.median(np.diff(peaks[peaks > 0.3])) == pytest.approx(freq, rel=0.02)


def test_the_simulation_integrates_the_equations_the_truth_linearises():
    """After the release the simulation carries δ = θ_r − θ_w; at any state its rates are the
    truth's locked model's (the drum's rate is −μ F_z / M; no load ripple here)."""
    rng = np.random.default_rng(3)
    for susp in ("compliant", "rigid"):
        case = sim.Case("x", sim.Params(KT=15000.0, suspension=susp), ripple_n=0.0)
        rhs = sim.locked_phase_rhs(case)
        for _ in range(5):
            thr, wr, z, thw, ww, v = rng.normal(0, [0.05, 3.0, 1e-3, 0.02, 2.0, 1.0]) + [0.1, 0, 1e-3, 0.04, 0, 6.0]
            if susp == "rigid":
                thw = ww = 0.0
            y = np.array([thr - thw, wr, z, thw, ww, v])
            got = np.array(rhs(0.0, y))
            x = [thr, wr, z] if susp == "rigid" else [thr, wr, z, thw, ww]
            want = sim.locked_rhs(np.array(x), v, case.p)
            assert got[[0, 1, 2]] == pytest.approx([want[0] - (0 if susp == "rigid" else want[3]), want[1], want[2]])
            if susp == "compliant":
                assert got[[3, 4]] == pytest.approx(want[[3, 4]])
            _, _, mu = sim.ring_rates(thr - thw, wr, z, ww, v, case.p.Fz, case.p, abs(wr))
            assert got[5] == pytest.approx(-mu * case.p.Fz / case.p.M)


def _short_case(seed=7):
    """A 1.3 s test: a light drum from 12 m/s (ring and hub saturating while rolling), toothed hub."""
    p = sim.Params(KT=10000.0, M=100.0)
    sensors = sim.Sensors(hub_teeth=1024, ring_lpf_hz=60.0, ring_latency_s=0.003, drop=0.05)
    return sim.Case("short", p, v0=12.0, lock="const", tau_s=0.03, seed=seed, t_brake_s=0.2, tail_s=0.2,
                    sensors=sensors, overshoot=True)


@pytest.mark.slow
def test_a_log_decodes_back_to_its_samples(tmp_path):
    import can
    import cantools
    import foreign

    folder = sim.write_shared(tmp_path / "a")
    chans = sim.write_case(_short_case(), folder)
    db = cantools.database.load_file(str(folder / sim.DBC_NAME))
    got: dict[int, list] = {}
    for m in can.BLFReader(str(folder / "short.blf")):
        got.setdefault(m.arbitration_id, []).append((m.timestamp, db.decode_message(m.arbitration_id, m.data)))
    for name, ch in chans.items():
        msg_name, sig, _, (lo, hi), quantum = sim.SIGNALS[name]
        rows = got[db.get_message_by_name(msg_name).frame_id]
        assert len(rows) == ch.kept.sum() and (~ch.kept).sum() > 0
        stamps = np.array([r[0] for r in rows])
        values = np.array([r[1][sig] for r in rows])
        assert np.abs(stamps - ch.stamp[ch.kept]).max() < 1e-6
        assert np.abs(values - ch.value[ch.kept]).max() <= quantum / 2 + 1e-9
    assert np.isclose(chans["ring"].value.max(), 40.95875)  # saturated while rolling at 44 rad/s
    assert np.isclose(chans["hub"].value.max(), 327.67)
    assert (chans["hub"].value[-50:] == 0).all()  # at rest: not one tooth passes
    # the loader the benches use reads it
    (case,) = foreign.cases(folder)
    from rigreplay.models import crossings, load_rig, load_tire

    # its truth (the generator's Jacobian) is the project's model's v* of the tire and rig files it wrote
    model = crossings(load_tire(case.tire), load_rig(case.rig)).v_star_mps
    assert case.log.exists() and case.dbc.exists() and case.v_star_mps == pytest.approx(model, abs=0.005)
    assert 0.2 < case.lock_time_s < 0.24 and case.params["KT"] == 10000.0
    # the same seed, the same bytes
    sim.write_case(_short_case(), sim.write_shared(tmp_path / "b"))
    assert (tmp_path / "a" / "short.blf").read_bytes() == (tmp_path / "b" / "short.blf").read_bytes()


@pytest.mark.parametrize("law,v", [("relax", 3.0), ("relax", 7.0), ("elastoplastic", 4.0), ("rate_state", 3.0),
                                   ("rate_state", 7.0)])
def test_each_friction_laws_truth_is_its_own_simulations_growth(law, v):
    """Another friction law: the Jacobian of the law's own right-hand side (the truth's route) against
    the envelope of its full nonlinear simulation at a frozen speed, from a tiny perturbation."""
    p = sim.Params(KT=10000.0, law=law)
    sigma, freq = sim.growth(v, p)
    t, wr = sim.simulate_frozen(p, v, 2.0)
    i, _ = find_peaks(wr)
    keep = t[i] > 0.4
    rate = np.polyfit(t[i][keep], np.log(np.abs(wr[i][keep] - np.median(wr[t > 0.4]))), 1)[0]
    assert rate == pytest.approx(sigma, rel=0.08, abs=0.05)
    assert 1 / np.median(np.diff(t[i][keep])) == pytest.approx(freq, rel=0.02)


def test_steady_sliding_friction_of_each_law():
    """z_eq is a rest point of each law's state equation at v_r = v, and mu there is mu_eq: the
    rate-and-state law's steady friction is mu0 + (a - b) ln(v / V0) (Dieterich-Ruina)."""
    for law in sim.FRICTION_LAWS:
        p = sim.Params(law=law)
        for v in (0.5, 3.0, 12.0):
            zd, mu = sim.FRICTION_LAWS[law](v, sim.z_eq(v, p), 0.0, p, 1.0)
            assert abs(zd) < 1e-9 * max(1.0, abs(sim.z_eq(v, p))) * 1e3
            assert mu == pytest.approx(sim.mu_eq(v, p), rel=1e-6)
    p = sim.Params(law="rate_state")
    assert sim.mu_eq(2.5, p) == pytest.approx(p.rs_mu0 + (p.rs_a - p.rs_b) * math.log((2.5 + sim.V_EPS) / p.rs_v0))
    # the nearest LuGre file's Stribeck curve follows the law's steady friction to a few percent
    near = sim.nearest_lugre(p)
    v = np.geomspace(0.5, 12.0, 9)
    assert np.allclose([sim.stribeck(x, near) for x in v], [sim.mu_eq(x, p) for x in v], rtol=0.06)


@pytest.mark.slow
def test_a_heat_fade_lowers_v_star_to_where_the_drum_meets_it():
    case = next(c for c in sim.matrix() if c.name.startswith("l04"))
    tr = sim.simulate(case)
    _, cold = sim.crossings(case.p, lo=0.3, hi=20.0, dv=0.02)
    _, faded = sim._faded_crossings(case, tr)
    t_at = tr.t[np.argmin(np.abs(tr.v - faded) + 1e3 * (tr.t < tr.t_lock))]
    assert faded < cold
    assert faded == pytest.approx(sim.crossings(case.p, lo=0.3, hi=20.0, dv=0.02,
                                                fade=sim.fade_at(t_at, case.p, case.t_brake_s))[1], abs=0.02)
