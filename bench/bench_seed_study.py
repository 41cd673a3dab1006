"""The seed study of issue #41: logs that differ only in the sensors' noise seed (the physics, and
so the truth, fixed), each analyzed as `rigreplay analyze` does, per tire and ring-noise level:
the truth, the mean of v* measured, its bias (± its standard error), the spread over the seeds,
the mean reported sd (the 95 % interval's half-width / 1.96), their ratio (the issue's target
0.8-1.5) and the coverage of the 95 % intervals with its binomial (Clopper-Pearson) 95 % range.

Logs from the independent generator (bench/indep_sim.py: its own physics, lock and sensors;
nothing of the project's): two LuGre tires (K_T 15000 and 20000 N m/rad, the issue's cases) and
three friction laws LuGre cannot represent (l01's first-order relaxation, l02's elasto-plastic
bristle, l03's rate-and-state), at three ring-noise levels.
The trajectory of a case is simulated once; each seed draws the sensors again.

Usage: python bench/bench_seed_study.py [--seeds 25] [--noise 0.0157,0.0524,0.1] [--workers 2]
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import tempfile
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

os.environ.setdefault("NUMBA_CPU_NAME", "generic")  # the kernels `make setup` compiled (as the CLI's processes)
HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import indep_sim as S  # noqa: E402

RPM = 2 * np.pi / 60  # rad/s per rpm


def base_cases() -> list:
    """Two LuGre tires (the issue's) and the friction laws LuGre cannot represent (bench/indep_sim.py's
    l01 relaxation, l02 elasto-plastic, l03 rate-and-state: each with the nearest LuGre tire file)."""
    laws = {c.name.split("_")[0]: c for c in S.law_matrix()}
    return [S._c("kt15000", 15000, 1.5, (1.0, 0.6), 9400, 2100, 400, 10, "exp", 0.050, 1),
            S._c("kt20000", 20000, 1.5, (1.0, 0.6), 9400, 2100, 400, 10, "exp", 0.050, 1),
            laws["l01"], laws["l02"], laws["l03"]]


_TRAJ: dict = {}


def _job(args) -> tuple:
    """(case name, noise, seed, v* measured or None, reported sd or None, status, Cramér-Rao sd or None)."""
    case, noise, seed, folder, passage, averaging, hub, overrides = args
    from rigreplay.replay.analysis.analyze import AnalysisOptions
    from rigreplay.replay.analysis.oscillation import EstimatorOptions
    from rigreplay.replay.logs import LogOptions, analyze_log

    est = dataclasses.replace(EstimatorOptions(), passage_terms=passage != "off", passage_amplitude=passage == "both",
                              shape_averaging=averaging == "on", joint_hub=hub == "on", **overrides)
    key = case.name
    if key not in _TRAJ:  # one trajectory per case and worker process
        _TRAJ[key] = S.simulate(case)
    tr = _TRAJ[key]
    c = dataclasses.replace(case, seed=1000 + seed, sensors=dataclasses.replace(case.sensors, ring_noise=noise))
    name = f"{case.name}_n{noise:g}_s{seed}"
    msgs = S.frames(S._load_db(), S.channels(c, tr))
    log = Path(folder) / f"{name}.blf"
    S.write_blf(log, msgs)
    (Path(folder) / f"{name}.tire.toml").write_text(S.tire_toml(c))
    (Path(folder) / f"{name}.rig.toml").write_text(S.rig_toml(c))
    a = analyze_log(log, LogOptions(tire=Path(folder) / f"{name}.tire.toml", rig=Path(folder) / f"{name}.rig.toml",
                                    dbc=Path(folder) / "daq_rig.dbc", channels=Path(folder) / "channels.toml",
                                    analysis=AnalysisOptions(oscillation=est)))
    log.unlink()
    (e,) = a.summary().events[:1] or [None]
    if e is None:
        return case.name, noise, seed, None, None, "no event", None
    ci = e.v_star_measured_ci_mps
    sd = None if ci is None else (ci[1] - ci[0]) / (2 * 1.959964)
    return (case.name, noise, seed, e.v_star_measured_mps, sd, str(e.v_star_measured_status),
            cramer_rao_sd(a.events[0], est))


def cramer_rao_sd(ea, opt) -> float | None:
    """The Cramér-Rao bound of v* [m/s] over the event's windows for the sigma(v) family its fit
    chose: the Fisher information of ln A_hat (variance se^2 / (A^2 + se^2), the noise floor's
    model) in the fit's coefficients at the fitted amplitude, the windows' overlap counted
    (step_fraction of the information), no misfit floor; then the delta method at v*. The windows
    are the ones the estimate used (the ring's, or the ring's with the hub's evidence combined in:
    then the joint bound)."""
    from rigreplay.replay.analysis.growth_fit import _cumulative, _grid

    fit, a, vs = ea.estimate.fit, ea.estimate.amplitude, ea.v_star_measured
    if fit is None or vs.v_star_mps is None:
        return None
    sub = a.subset(fit.mask)
    g = _grid(sub, ea.estimate.fit_t_s, ea.estimate.fit_v_mps, None)
    phi = fit.basis(g.v_mps)
    a_grid = np.exp(np.interp(g.t_s, sub.t_s, fit.ln_amplitude))  # the describing-function terms' A, if any
    cols = [_cumulative(g, phi[:, j], sub.t_s) for j in range(phi.shape[1])]
    cols += [_cumulative(g, a_grid ** k, sub.t_s) for k in fit.amplitude_powers]
    X = np.c_[np.ones(sub.t_s.size), np.stack(cols, 1)]
    e2, s2 = np.exp(2 * fit.ln_amplitude), sub.amplitude_se_radps ** 2
    d = e2 / (e2 + 2 * s2)  # d ln A_hat / d ln A
    info = (X * (d ** 2 / (s2 / (e2 + s2)))[:, None]).T @ X * min(1.0, opt.step_fraction)
    nb = fit.n_basis
    cov = np.linalg.inv(info)[1:1 + nb, 1:1 + nb]
    r = vs.v_star_mps
    p = fit.basis(np.array([r]))[0]
    slope = float((fit.sigma(np.array([r + 1e-3]))[0] - fit.sigma(np.array([r - 1e-3]))[0])[0] / 2e-3)
    return float(np.sqrt(p @ cov @ p) / abs(slope))


def clopper_pearson(k: int, n: int, level: float = 0.95) -> tuple[float, float]:
    from scipy.stats import beta

    a = (1 - level) / 2
    lo = 0.0 if k == 0 else float(beta.ppf(a, k, n - k + 1))
    hi = 1.0 if k == n else float(beta.ppf(1 - a, k + 1, n - k))
    return lo, hi


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=25)
    ap.add_argument("--noise", default=f"{0.15 * RPM:.4f},{0.5 * RPM:.4f},0.1", help="ring noise levels, rad/s")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--passage", choices=("off", "rate", "both"), default="off",
                    help="the estimator's passage terms (replay/analysis/passage.py): off (the default estimator), "
                         "the rate term, or the rate term and the model's amplitude term where BIC prefers it")
    ap.add_argument("--averaging", choices=("on", "off"), default="on",
                    help="v* averaged over the candidate shapes of sigma(v) (vstar.averaged; on: the default estimator)")
    ap.add_argument("--hub", choices=("on", "off"), default="on",
                    help="the hub speed fitted beside the ring's where it carries the mode (on: the default estimator)")
    ap.add_argument("--only", action="append", default=[], metavar="CASE", help="only this case (repeatable)")
    ap.add_argument("--set", action="append", default=[], metavar="OPTION=VALUE",
                    help="an EstimatorOptions field for this run (e.g. misfit_floor=0.005; repeatable)")
    args = ap.parse_args()
    noises = [float(x) for x in args.noise.split(",")]
    cases = [c for c in base_cases() if not args.only or c.name in args.only]
    from common import option_values

    overrides = option_values(args.set)
    truth = {c.name: S.crossings(c.p)[1] for c in cases}
    with tempfile.TemporaryDirectory() as d:
        S.write_shared(Path(d))
        jobs = [(c, n, s, d, args.passage, args.averaging, args.hub, overrides) for c in cases for n in noises for s in range(args.seeds)]
        with ProcessPoolExecutor(args.workers) as pool:
            results = list(pool.map(_job, jobs, chunksize=max(1, args.seeds // 4)))
    from rigreplay.replay.analysis.oscillation import EstimatorOptions

    allowance = EstimatorOptions().model_error_mps
    print(f"{args.seeds} seeds per row, passage terms {args.passage}, shape averaging {args.averaging}, hub "
          f"{args.hub}; v* measured "
          "against the frozen truth of the generator's own model. 'data sd': the reported sd without the fixed "
          f"allowance (model_error_mps = {allowance:g} m/s, in quadrature), with its ratio and coverage")
    print("| case | ring noise [rad/s] | truth v* | mean | bias ± se | sd over seeds | reported sd | reported / "
          "actual | coverage (95 % range) | data sd | data / actual | data coverage | Cramér-Rao sd | actual / CR | statuses |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for c in cases:
        for n in noises:
            rows = [r for r in results if r[0] == c.name and r[1] == n]
            got = [(v, sd) for _, _, _, v, sd, _, _ in rows if v is not None and sd is not None]
            crb = [x[6] for x in rows if x[6] is not None]
            statuses = {}
            for r in rows:
                statuses[r[5]] = statuses.get(r[5], 0) + 1
            said = ", ".join(f"{k} {v}" for k, v in sorted(statuses.items()))
            if len(got) < 3:
                print(f"| {c.name} | {n:.4f} | {truth[c.name]:.3f} | | | | | | | | | | | | {said} |")
                continue
            v = np.array([g[0] for g in got])
            sd = np.array([g[1] for g in got])
            t = truth[c.name]
            k = int(np.sum(np.abs(v - t) <= 1.959964 * sd))
            lo, hi = clopper_pearson(k, v.size)
            spread = float(v.std(ddof=1))
            data_sd = np.sqrt(np.maximum(sd ** 2 - allowance ** 2, 0.0))
            kd = int(np.sum(np.abs(v - t) <= 1.959964 * data_sd))
            print(f"| {c.name} | {n:.4f} | {t:.3f} | {v.mean():.3f} | {v.mean() - t:+.4f} ± {spread / np.sqrt(v.size):.4f} "
                  f"| {spread:.4f} | {sd.mean():.4f} | {sd.mean() / spread:.1f} | {k}/{v.size} ({100 * lo:.0f}-"
                  f"{100 * hi:.0f} %) | {data_sd.mean():.4f} | {data_sd.mean() / spread:.2f} | {kd}/{v.size} | "
                  + (f"{np.mean(crb):.4f} | {spread / np.mean(crb):.2f}" if crb else " | ") + f" | {said} |")
    print(json.dumps({"truth": truth}))


if __name__ == "__main__":
    main()
