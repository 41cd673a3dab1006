"""What a test's passage adds to the model's frozen sigma(v) (replay/analysis/passage.py), each
term against a route that shares nothing with its formula:

- the rate term (adiabatic theory from the eigenvectors) against the LINEAR model integrated
  with the drum decelerating (scipy's solve_ivp on x' = J(v(t)) x, the Jacobians the model's):
  where the ring speed's envelope stops decaying;
- the amplitude term (the project's nonlinear model at a frozen speed) against the independent
  generator's own nonlinear model (bench/indep_sim.py) at the same speed and kick."""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.signal import find_peaks

from rigreplay.models import load_rig, load_tire, pack
from rigreplay.models.stability import frozen_jacobian, growth_rate
from rigreplay.replay.analysis.passage import gamma_per_s_per_radps, rate_per_mps

from ..conftest import SAMPLES

BENCH = Path(__file__).resolve().parents[2] / "bench"


def _crossing(v, s) -> float:
    o = np.argsort(v)
    v, s = np.asarray(v)[o], np.asarray(s)[o]
    i = int(np.flatnonzero((s[:-1] > 0) & (s[1:] <= 0))[0])
    return float(v[i] + (v[i + 1] - v[i]) * s[i] / (s[i] - s[i + 1]))


@pytest.mark.slow
def test_the_rate_term_predicts_where_a_decelerating_linear_mode_stops_decaying():
    tire, rig = load_tire(SAMPLES / "tires/tire2.toml"), load_rig(SAMPLES / "rig.toml")
    p, tab = pack(tire, rig, model=None, normal_load_n=2100.0)
    vs = np.linspace(2.5, 7.5, 201)
    jacs = np.array([frozen_jacobian(float(v), p, tab) for v in vs])
    sigma = growth_rate(tire, rig, vs, normal_load_n=2100.0).sigma_per_s
    v_star = _crossing(vs, sigma)
    decel = 4.0  # m/s^2: the drum from 7 to 3 m/s in one second
    v_of = lambda t: 7.0 - decel * t  # noqa: E731

    def rhs(t, x):
        j = int(np.clip(np.searchsorted(vs, v_of(t)), 1, vs.size - 1))
        f = (v_of(t) - vs[j - 1]) / (vs[j] - vs[j - 1])
        return ((1 - f) * jacs[j - 1] + f * jacs[j]) @ x

    x0 = np.linalg.eig(jacs[np.searchsorted(vs, 7.0)])[1][:, 0].real
    t = np.arange(0.0, 1.0, 2e-4)
    x = solve_ivp(rhs, (0.0, 1.0), x0, t_eval=t, rtol=1e-10, atol=1e-14, max_step=1e-3).y[1]  # the ring speed
    pk, _ = find_peaks(np.abs(x))
    tp, lp = t[pk], np.log(np.abs(x[pk]))
    slope = np.gradient(lp, tp)  # d ln A / dt at the peaks (a smooth envelope: no noise here)
    keep = (tp > 0.1) & (tp < 0.9)
    seen = _crossing(v_of(tp[keep]), np.convolve(slope[keep], np.ones(5) / 5, mode="same"))
    predicted = _crossing(vs, sigma - decel * rate_per_mps(vs, p, tab))
    assert abs(predicted - v_star) > 0.005  # a shift the test can see
    assert seen - v_star == pytest.approx(predicted - v_star, rel=0.35, abs=0.004)


@pytest.mark.slow
def test_the_amplitude_term_is_the_independent_generators(tmp_path):
    sys.path.insert(0, str(BENCH))
    import indep_sim as S
    from bench_amplitude_bias import frozen_sigma

    case = S._c("g", 15000, 1.5, (1.0, 0.6), 9400, 2100, 400, 10, "exp", 0.05, 7)
    (tmp_path / "t.toml").write_text(S.tire_toml(case))
    (tmp_path / "r.toml").write_text(S.rig_toml(case))
    tire, rig = load_tire(tmp_path / "t.toml"), load_rig(tmp_path / "r.toml")
    v_star = S.crossings(case.p)[1]
    vs = np.geomspace(0.05, 11.0, 60)
    sigma = growth_rate(tire, rig, vs, normal_load_n=2100.0).sigma_per_s
    ours = float(np.interp(v_star, vs, gamma_per_s_per_radps(tire, rig, model=None, normal_load_n=2100.0, v_mps=vs,
                                                            sigma_per_s=sigma)))
    (s_small, _), (s_big, a_big) = frozen_sigma(case.p, v_star, 1e-4), frozen_sigma(case.p, v_star, 0.5)
    theirs = (s_big - s_small) / a_big
    assert theirs < -0.01 and ours == pytest.approx(theirs, rel=0.2)


@pytest.mark.slow
def test_the_amplitude_term_at_the_oscillations_own_amplitude_is_the_independent_generators(tmp_path):
    """``PassageModel.amplitude_sigma_per_s`` (the project's nonlinear model at a frozen speed, at the
    amplitude asked for) against the independent generator's own nonlinear model at the same speed and
    amplitude, from a small oscillation to one where the linear gamma A overstates it."""
    sys.path.insert(0, str(BENCH))
    import indep_sim as S
    from bench_amplitude_bias import frozen_sigma

    from rigreplay.replay.analysis.passage import PassageModel

    case = S._c("g", 15000, 1.5, (1.0, 0.6), 9400, 2100, 400, 10, "exp", 0.05, 7)
    (tmp_path / "t.toml").write_text(S.tire_toml(case))
    (tmp_path / "r.toml").write_text(S.rig_toml(case))
    pm = PassageModel(load_tire(tmp_path / "t.toml"), load_rig(tmp_path / "r.toml"), None, 2100.0)
    v_star = S.crossings(case.p)[1]
    s_small, _ = frozen_sigma(case.p, v_star, 1e-4)
    got = []
    for kick in (1.0, 4.0, 15.0):
        s, a = frozen_sigma(case.p, v_star, kick)
        ours = pm.amplitude_sigma_per_s(v_star, a)
        assert ours == pytest.approx(s - s_small, rel=0.15), (kick, a)
        got.append((a, s - s_small))
    (a1, d1), _, (a3, d3) = got
    assert a3 > 5.0 and d3 / a3 > 1.1 * d1 / a1  # not linear in A: less per rad/s at 6 rad/s than at 0.8


def test_the_passage_correction_is_an_option_that_says_what_it_did_and_keeps_the_truth():
    """Off by default; on, v* moves by what the reason says, and the 95 % interval (the data's and the
    amplitude term's, no fixed allowance) still holds the simulator's truth (its tire file's v*)."""
    import dataclasses
    import json

    from rigreplay.decoders.recording import open_recording
    from rigreplay.replay.analysis.analyze import AnalysisOptions, analyze, resolve_parameters
    from rigreplay.replay.analysis.oscillation import EstimatorOptions

    assert EstimatorOptions().passage_correction is False
    log = SAMPLES / "tire_stiff_v10.blf"
    rec = open_recording(log)
    tire, rig = resolve_parameters(rec, None, None)
    est = dataclasses.replace(EstimatorOptions(), passage_correction=True, model_error_mps=0.0)
    (e,) = analyze(rec, tire, rig, AnalysisOptions(oscillation=est)).summary().events
    truth = json.loads(log.with_name(log.name + ".truth.json").read_text())["v_star_mps"]
    assert e.v_star_measured_ci_mps[0] <= truth <= e.v_star_measured_ci_mps[1]
    assert "corrected for the test's passage through it" in e.v_star_measured_note
    (plain,) = analyze(rec, tire, rig).summary().events
    moved = f"{plain.v_star_measured_mps:.2f} -> {e.v_star_measured_mps:.2f} m/s"
    assert moved in e.v_star_measured_note
