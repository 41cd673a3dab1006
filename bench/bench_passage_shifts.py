"""Issue #41: what the model's passage terms predict a test's v* to differ from the frozen truth
by, beside the error v* measured has (the independent generator's cases: the seed study's five,
bench/indep_sim.py's matrix and its friction laws), per event: the error, the rate term's shift
(v̇ rate(v*) / |dsigma/dv|), the amplitude term's (gamma(v*) A(v*) / |dsigma/dv|: the tire
file's model, linear in A), their sum, the amplitude at v*, the deceleration and the fit's own
sd (the interval without the fixed allowance). Whether a per-event structural term built from
them could replace ``model_error_mps``: see docs/estimation.md ("Why the fixed allowance stays").

    .venv/bin/python bench/bench_passage_shifts.py
"""
from __future__ import annotations

import dataclasses
import os
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
os.environ.setdefault("NUMBA_CPU_NAME", "generic")
import indep_sim as S  # noqa: E402
from bench_seed_study import base_cases  # noqa: E402


@dataclass(frozen=True)
class Shifts:
    """One case's measured error and the model's predicted shifts [m/s], the ring amplitude at v*
    [rad/s], the deceleration there [m/s²] and the fit's sd without the allowance [m/s]."""
    error_mps: float
    rate_shift_mps: float
    amplitude_shift_mps: float
    amplitude_radps: float
    vdot_mps2: float
    sd_fit_mps: float


def run(case, folder: Path) -> tuple[float | None, Shifts | None]:
    """The case written to ``folder`` and analyzed: (truth v*, its shifts; None where not measured)."""
    from rigreplay.replay.logs import LogOptions, analyze_log

    tr = S.simulate(case)
    c = dataclasses.replace(case, seed=1000)
    log = folder / f"{case.name}.blf"
    S.write_blf(log, S.frames(S._load_db(), S.channels(c, tr)))
    (folder / f"{case.name}.tire.toml").write_text(S.tire_toml(c))
    (folder / f"{case.name}.rig.toml").write_text(S.rig_toml(c))
    a = analyze_log(log, LogOptions(tire=folder / f"{case.name}.tire.toml", rig=folder / f"{case.name}.rig.toml",
                                    dbc=folder / "daq_rig.dbc", channels=folder / "channels.toml"))
    truth = S.crossings(case.p)[1]
    return truth, shifts_of(a, a.events[0], truth)


def shifts_of(a, ea, truth: float, allowance_mps: float | None = None) -> Shifts | None:
    """One event ``ea`` of the analysis ``a``: its error against ``truth`` and the model's predicted
    shifts at the v* measured (None where none was); the fit's sd is the interval's without the
    fixed allowance ``allowance_mps`` (None: the default estimator's)."""
    from rigreplay.replay.analysis.mode_model import mode_model
    from rigreplay.replay.analysis.oscillation import EstimatorOptions

    vs = ea.v_star_measured
    if vs.v_star_mps is None:
        return None
    fit, amp, r = ea.estimate.fit, ea.estimate.amplitude, vs.v_star_mps
    fz = float(np.nanmean(a.recording.frame["normal_load_n"].to_numpy()[ea.event.i_rest:ea.event.i_end]))
    mm = mode_model(a.tire, a.rig, model=None, normal_load_n=fz, v_max_mps=max(12.0, r + 2), passage=True)
    s = fit.sigma(np.array([r - 1e-3, r + 1e-3]))[0]
    slope = (s[1] - s[0]) / 2e-3
    near = np.argsort(np.abs(amp.v_mps - r))[:6]
    a_star = float(amp.amplitude_radps[near[0]])
    vdot = float(np.polyfit(amp.t_s[near], amp.v_mps[near], 1)[0])
    half = (vs.ci_mps[1] - vs.ci_mps[0]) / 2 / 1.96
    allowance = EstimatorOptions().model_error_mps if allowance_mps is None else allowance_mps
    return Shifts(r - truth, -(vdot * float(mm.rate(np.array([r]))[0])) / slope,
                  -(float(mm.gamma(np.array([r]))[0]) * a_star) / slope, a_star, vdot,
                  float(np.sqrt(max(half ** 2 - allowance ** 2, 0))))


def main() -> int:
    """The table of every case (see the module doc)."""
    with tempfile.TemporaryDirectory() as d:
        folder = S.write_shared(Path(d))
        print(f"{'case':34s} {'truth':>6s} {'err':>7s} {'d_rate':>7s} {'d_amp':>7s} {'sum':>7s} {'A':>6s} "
              f"{'vdot':>6s} {'sd_fit':>6s}   [m/s; A rad/s; vdot m/s²]")
        for c in base_cases() + S.matrix() + S.law_matrix():
            try:
                truth, x = run(c, folder)
            except Exception as exc:  # noqa: BLE001 -- one case's failure is a row, not the end of the table
                print(f"{c.name:34s} failed: {type(exc).__name__}: {exc}")
                continue
            if x is None:
                print(f"{c.name:34s} {'-' if truth is None else format(truth, '6.2f'):>6s}  not measured")
                continue
            print(f"{c.name:34s} {truth:6.2f} {x.error_mps:+7.3f} {x.rate_shift_mps:+7.3f} {x.amplitude_shift_mps:+7.3f} "
                  f"{x.rate_shift_mps + x.amplitude_shift_mps:+7.3f} {x.amplitude_radps:6.2f} {x.vdot_mps2:6.2f} "
                  f"{x.sd_fit_mps:6.3f}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
