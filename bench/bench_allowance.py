"""Issue #41: is the fixed allowance (``EstimatorOptions.model_error_mps``, 0.06 m/s in quadrature)
still load-bearing, and does anything the log shows predict the error it covers? Every measured
event of the three corpora (``../shared/foreign_logs``, bench/indep_sim.py's matrix and laws, the
project's bench/vstar_matrix.py), one seed each: the error of v* measured, the interval's sd
without the allowance (the data's), the amplitude at v*, the model's predicted passage shift
(rate + amplitude terms, replay/analysis/passage.py) and the model-alongside misfit; then the
coverage of the 95 % intervals and their median half-width for allowances 0 .. 0.06 m/s, and how
the error correlates with each observable.

    .venv/bin/python bench/bench_allowance.py [--table]
"""
from __future__ import annotations

import argparse
import sys
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
ALLOWANCES = (0.0, 0.02, 0.03, 0.04, 0.05, 0.06)


@dataclass(frozen=True)
class EventError:
    """One measured event: its corpus and case, v* truth and error [m/s], the data's sd [m/s],
    the ring amplitude at v* [rad/s], the model misfit, the predicted passage shifts [m/s] (rate,
    amplitude) and whether the fit carries describing-function terms (the amplitude taken out)."""
    corpus: str
    case: str
    truth_mps: float
    error_mps: float
    sd_data_mps: float
    amplitude_radps: float
    misfit: float
    rate_shift_mps: float
    amplitude_shift_mps: float
    describing_terms: bool

    @property
    def predicted_shift_mps(self) -> float:
        """The two predicted shifts together [m/s]."""
        return self.rate_shift_mps + self.amplitude_shift_mps


def event_errors(corpus: str, name: str, a, truth: float | None, allowance_mps: float | None = None) -> list[EventError]:
    """The measured events of one analysis ``a`` against ``truth`` (bench_passage_shifts.shifts_of)."""
    from bench_passage_shifts import shifts_of

    out = []
    for ea, summary in zip(a.events, a.summary().events, strict=True):
        x = None if truth is None else shifts_of(a, ea, truth, allowance_mps)
        if x is not None:
            out.append(EventError(corpus, name, truth, x.error_mps, x.sd_fit_mps, x.amplitude_radps,
                                  float(summary.model_rms_error_ratio), x.rate_shift_mps, x.amplitude_shift_mps,
                                  bool(ea.estimate.fit.amplitude_powers)))
    return out


def collect(est=None) -> list[EventError]:
    """Every corpus's measured events (the foreign corpora with their true tire files; the own
    matrix with the files its logs name), analyzed with the estimator's options ``est`` (None: the defaults)."""
    import foreign
    import vstar_matrix as vm
    from rigreplay.decoders.recording import open_recording
    from rigreplay.models import load_rig, load_tire
    from rigreplay.replay.analysis.analyze import AnalysisOptions, analyze, resolve_parameters

    opt = AnalysisOptions() if est is None else AnalysisOptions(oscillation=est)
    rows: list[EventError] = []
    for title, cases in foreign.corpora():
        for c in cases:
            a = analyze(open_recording(c.log, dbc=c.dbc, channels=c.channels), load_tire(c.tire), load_rig(c.rig), opt)
            rows += event_errors(title.split()[1], c.name, a, c.v_star_mps, opt.oscillation.model_error_mps)
    for c in vm.matrix(1):
        log = vm.make(c, Path("out/vstar_matrix"))
        rec = open_recording(log)
        rows += event_errors("own", c.name, analyze(rec, *resolve_parameters(rec, None, None), opt), vm.truth(log)["v_star_mps"],
                             opt.oscillation.model_error_mps)
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--table", action="store_true", help="also every event, largest error first")
    ap.add_argument("--set", action="append", default=[], metavar="OPTION=VALUE",
                    help="an EstimatorOptions field for this run (e.g. passage_correction=True; repeatable)")
    ap.add_argument("--rows", type=Path, help="also write every event's row to this JSON file")
    args = ap.parse_args(argv)
    warnings.simplefilter("ignore")
    import dataclasses

    from common import option_values

    from rigreplay.replay.analysis.oscillation import EstimatorOptions

    rows = collect(dataclasses.replace(EstimatorOptions(), **option_values(args.set)))
    if args.rows:
        import json
        args.rows.write_text(json.dumps([dataclasses.asdict(r) for r in rows]))
    err = np.array([r.error_mps for r in rows])
    sd = np.array([r.sd_data_mps for r in rows])
    if args.table:
        print(f"{'corpus':12s} {'case':34s} {'truth':>6s} {'err':>7s} {'sd data':>7s} {'A':>6s} {'shift':>7s} {'misfit':>6s}")
        for r in sorted(rows, key=lambda r: -abs(r.error_mps)):
            print(f"{r.corpus[:12]:12s} {r.case[:34]:34s} {r.truth_mps:6.2f} {r.error_mps:+7.3f} {r.sd_data_mps:7.3f} "
                  f"{r.amplitude_radps:6.2f} {r.predicted_shift_mps:+7.3f} {r.misfit:6.2f}")
    print(f"{len(rows)} measured events; the 95 % interval with the allowance k in quadrature:")
    print(f"{'k [m/s]':>8s} {'coverage':>10s} {'median half-width [m/s]':>24s}")
    for k in ALLOWANCES:
        half = 1.96 * np.hypot(sd, k)
        print(f"{k:8.2f} {int(np.sum(np.abs(err) <= half)):4d}/{len(err)} ({100 * np.mean(np.abs(err) <= half):4.1f} %)"
              f" {np.median(half):12.3f}")
    for name, x in (("model misfit", [r.misfit for r in rows]), ("amplitude at v*", [r.amplitude_radps for r in rows]),
                    ("data sd", sd)):
        print(f"correlation of |error| with the {name}: {np.corrcoef(np.abs(err), x)[0, 1]:+.2f}")
    print(f"correlation of the error with the predicted passage shift: "
          f"{np.corrcoef(err, [r.predicted_shift_mps for r in rows])[0, 1]:+.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
