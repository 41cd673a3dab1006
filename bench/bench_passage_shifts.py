"""Issue #41: what the model's passage terms predict a test's v* to differ from the frozen truth
by, beside the error v* measured has (the independent generator's cases: the seed study's three,
bench/indep_sim.py's matrix and its friction laws), per event: the error, the rate term's shift
(v̇ rate(v*) / |dsigma/dv|), the amplitude term's (gamma(v*) A(v*) / |dsigma/dv|: the tire
file's model, linear in A), their sum, the amplitude at v*, the deceleration and the fit's own
sd (the interval without the fixed allowance). Whether a per-event structural term built from
them could replace ``model_error_mps``: see docs/estimation.md.

Usage: python bench/bench_passage_shifts.py"""
import dataclasses, sys, tempfile, os
from pathlib import Path
import numpy as np
sys.path.insert(0, str(Path(__file__).resolve().parent))
os.environ.setdefault("NUMBA_CPU_NAME", "generic")
import indep_sim as S
from bench_seed_study import base_cases
from rigreplay.replay.logs import LogOptions, analyze_log
from rigreplay.replay.analysis.mode_model import mode_model

def run(case, d, seed=0, noise=None):
    tr = S.simulate(case)
    c = dataclasses.replace(case, seed=1000 + seed) if noise is None else dataclasses.replace(case, seed=1000+seed, sensors=dataclasses.replace(case.sensors, ring_noise=noise))
    log = Path(d) / f"{case.name}.blf"
    S.write_blf(log, S.frames(S._load_db(), S.channels(c, tr)))
    (Path(d) / f"{case.name}.tire.toml").write_text(S.tire_toml(c)); (Path(d) / f"{case.name}.rig.toml").write_text(S.rig_toml(c))
    a = analyze_log(log, LogOptions(tire=Path(d)/f"{case.name}.tire.toml", rig=Path(d)/f"{case.name}.rig.toml",
                                    dbc=Path(d)/"daq_rig.dbc", channels=Path(d)/"channels.toml"))
    truth = S.crossings(case.p)[1]
    ea = a.events[0]; vs = ea.v_star_measured
    if vs.v_star_mps is None: return case.name, truth, None
    est = ea.estimate; fit = est.fit; amp = est.amplitude
    r = vs.v_star_mps
    mm = mode_model(a.tire, a.rig, model=None, normal_load_n=float(np.nanmean(a.recording.frame["normal_load_n"].to_numpy()[ea.event.i_rest:ea.event.i_end])), v_max_mps=12, passage=True)
    s1 = fit.sigma(np.array([r - 1e-3, r + 1e-3]))[0]; slope = (s1[1] - s1[0]) / 2e-3
    i = int(np.argmin(np.abs(amp.v_mps - r)))
    A = float(amp.amplitude_radps[i])
    j = np.argsort(np.abs(amp.v_mps - r))[:6]
    vdot = float(np.polyfit(amp.t_s[j], amp.v_mps[j], 1)[0])
    d_rate = -(vdot * float(mm.rate(np.array([r]))[0])) / slope
    d_amp = -(float(mm.gamma(np.array([r]))[0]) * A) / slope
    half = (vs.ci_mps[1] - vs.ci_mps[0]) / 2 / 1.96
    sd_fit = float(np.sqrt(max(half**2 - 0.06**2, 0)))
    return case.name, truth, dict(err=r - truth, d_rate=d_rate, d_amp=d_amp, A=A, vdot=vdot, slope=slope, sd_fit=sd_fit)

with tempfile.TemporaryDirectory() as d:
    S.write_shared(Path(d))
    cases = base_cases() + S.matrix() + S.law_matrix()
    print(f"{'case':34s} {'truth':>6s} {'err':>7s} {'d_rate':>7s} {'d_amp':>7s} {'sum':>7s} {'A':>6s} {'vdot':>6s} {'sd_fit':>6s}")
    for c in cases:
        try:
            name, t, x = run(c, d)
        except Exception as e:
            print(c.name, "failed", type(e).__name__, e); continue
        if x is None:
            print(f"{name:34s} {'-' if t is None else format(t, '6.2f'):>6s}  not measured")
            continue
        print(f"{name:34s} {t:6.2f} {x['err']:+7.3f} {x['d_rate']:+7.3f} {x['d_amp']:+7.3f} {x['d_rate']+x['d_amp']:+7.3f} {x['A']:6.2f} {x['vdot']:6.2f} {x['sd_fit']:6.3f}", flush=True)
