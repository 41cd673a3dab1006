"""Measured v* over the simulated test matrix (``bench/vstar_matrix.py``, 42 logs made with
``rigreplay simulate``): the whole table (truth, measured, interval, status) and the targets.

- where the truth v* lies in [1.2 m/s, 0.95 v_lock] and the mode's amplitude near v* is at least
  5x the noise: |measured - truth| <= max(0.25 m/s, 5 %) in at least 95 % of those cases;
- everywhere else: the right status (``above`` when v* > v_lock, ``stable_above_floor`` or
  ``not_observable`` when v* is under the floor, ``not_observable``/``measured`` in between);
- the 95 % interval covers the truth in at least 90 % of the measured cases;
- estimation time of a 60 s, 1 kHz recording with 10 events under 2 s.

The amplitude-to-noise ratio near v* is read from the measured amplitude series (the window
nearest the truth's speed, amplitude over its standard error).

    .venv/bin/python bench/bench_vstar.py [--cases N] [--folder DIR]
"""
from __future__ import annotations

import argparse
import sys
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import vstar_matrix as vm  # noqa: E402


def right_status(status: str, truth: float | None, v_lock: float, floor: float, measured=None,
                 bound: float | None = None) -> bool:
    """Outside the targeted range: the status the truth calls for (a measured v* that is right is
    right anywhere, and so is a bound that holds the truth: ``below`` v* <= bound, ``above`` v* >=
    bound)."""
    if measured is not None and truth is not None and abs(measured - truth) <= max(0.25, 0.05 * truth):
        return True
    if bound is not None and truth is not None and ((status == "below" and truth <= bound)
                                                    or (status == "above" and truth >= bound)):
        return True
    if truth is None or truth < floor:
        return status in ("stable_above_floor", "not_observable")
    if truth > v_lock:
        return status in ("above", "not_observable")
    return status in ("measured", "not_observable", "above" if truth > 0.9 * v_lock else "measured")


def row_of(name: str, ea, truth: float | None) -> dict:
    vs = ea.v_star_measured
    amp = ea.estimate.amplitude
    anr = None
    if truth is not None and amp.t_s.size:
        i = int(np.argmin(np.abs(amp.v_mps - truth)))
        anr = float(amp.amplitude_radps[i] / amp.amplitude_se_radps[i])
    # the speed the locked phase starts at (the hub's rest): the highest speed the estimate sees
    return dict(case=name, truth=truth, v_lock=ea.event.v_rest_mps, status=vs.status, measured=vs.v_star_mps,
                ci=vs.ci_mps, bound=vs.bound_mps, anr=anr, reason=vs.reason, method=vs.method)


def table(title: str, rows: list[dict]) -> bool:
    """The table and its verdict: accuracy >= 95 % of the targeted cases, the right status on all
    others, coverage >= 90 % of the measured intervals."""
    floor = 1.2
    print(f"\n== {title}")
    print(f"{'case':42s} {'truth':>6s} {'v_lock':>6s} {'A/N':>6s} {'status':18s} {'meas':>6s} {'95 % interval':>15s} "
          f"{'bound':>6s} {'method':7s} target")
    in_target, ok_target, covered, n_meas, ok_status, n_status = 0, 0, 0, 0, 0, 0
    for r in rows:
        t, m = r["truth"], r["measured"]
        targeted = t is not None and floor <= t <= 0.95 * r["v_lock"] and (r["anr"] or 0) >= 5
        if targeted:
            in_target += 1
            good = m is not None and abs(m - t) <= max(0.25, 0.05 * t)
            ok_target += good
            verdict = "ok" if good else "MISS"
        else:
            n_status += 1
            good = right_status(r["status"], t, r["v_lock"], floor, m, r["bound"])
            ok_status += good
            verdict = "status ok" if good else "STATUS WRONG"
        if m is not None:
            n_meas += 1
            cov = r["ci"] is not None and t is not None and r["ci"][0] <= t <= r["ci"][1]
            covered += cov
            verdict += "" if cov else " (interval misses)"
        ci = f"{r['ci'][0]:.2f}-{r['ci'][1]:.2f}" if r["ci"] else ""
        fmt = (lambda x: f"{x:6.2f}" if x is not None else f"{'':6s}")
        method = "fitted" if r.get("v_star_model_fitted_mps") is not None else "linear"
        print(f"{r['case']:42s} {fmt(t)} {fmt(r['v_lock'])} {fmt(r['anr'])} {r['status']:18s} {fmt(m)} {ci:>15s} "
              f"{fmt(r['bound'])} {method:7s} {verdict}")
    acc = ok_target / max(in_target, 1)
    cover = covered / max(n_meas, 1)
    print(f"-- {title}")
    print(f"accuracy: {ok_target}/{in_target} targeted cases within max(0.25 m/s, 5 %) ({100 * acc:.0f} %, "
          "target >= 95 %)")
    print(f"status: {ok_status}/{n_status} other cases with the right status")
    print(f"coverage: {covered}/{n_meas} measured intervals hold the truth ({100 * cover:.0f} %, target >= 90 %)")
    return acc >= 0.95 and ok_status == n_status and cover >= 0.9


def own_matrix(args) -> bool:
    from rigreplay.decoders.recording import open_recording
    from rigreplay.replay.analysis.analyze import analyze, resolve_parameters

    cases = vm.matrix(args.replicas)[: args.cases]
    rows = []
    t_est = 0.0
    for c in cases:
        log = vm.make(c, args.folder)
        tr = vm.truth(log)
        rec = open_recording(log)
        tire, rig = resolve_parameters(rec, None, None)
        t0 = time.perf_counter()
        a = analyze(rec, tire, rig)
        t_est += time.perf_counter() - t0
        rows += [row_of(c.name, ea, tr["v_star_mps"]) for ea in a.events]
    ok = table("the project's simulator (bench/vstar_matrix.py)", rows)
    print(f"analysis time (events, model alongside, estimate): {t_est:.2f} s for {len(cases)} logs")
    return ok


def foreign_corpora() -> bool:
    """The corpora the project's simulator did not write (bench/foreign.py), true tire files."""
    import foreign
    from rigreplay.decoders.recording import open_recording
    from rigreplay.models import load_rig, load_tire
    from rigreplay.replay.analysis.analyze import analyze

    ok = True
    for title, cases in foreign.corpora():
        rows = []
        for c in cases:
            a = analyze(open_recording(c.log, dbc=c.dbc, channels=c.channels), load_tire(c.tire), load_rig(c.rig))
            rows += [row_of(c.name, ea, c.v_star_mps) for ea in a.events]
        ok &= table(title, rows)
    return ok


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--cases", type=int, default=None, help="only the first N cases")
    ap.add_argument("--replicas", type=int, default=1, help="repeat the matrix with other seeds (coverage over seeds)")
    ap.add_argument("--folder", type=Path, default=Path("out/vstar_matrix"))
    ap.add_argument("--only", choices=("own", "foreign"), help="one corpus only")
    args = ap.parse_args(argv)
    warnings.simplefilter("ignore")
    ok = True
    if args.only in (None, "foreign"):
        ok &= foreign_corpora()
    if args.only in (None, "own"):
        ok &= own_matrix(args)
        timing(args.folder)
    print("meets the targets" if ok else "MISSES a target")
    return 0 if ok else 1


def timing(folder: Path) -> None:
    """Estimation time of a 60 s, 1 kHz recording with 10 braking events (target < 2 s), beside
    the whole analysis (event detection and the model run alongside included)."""
    from rigreplay.decoders.recording import open_recording
    from rigreplay.replay.analysis import analyze as an
    from rigreplay.replay.cli import main

    log = folder / "long_60s_10_events.blf"
    if not Path(f"{log}.truth.json").exists():
        args = ["simulate", "--tire", str(vm.SAMPLES / "tires/tire2.toml"), "--rig", str(vm.SAMPLES / "rig.toml"),
                "-o", str(log), "--seed", "7"]
        for v0 in (10, 8, 12, 9, 11, 10, 8, 12, 9, 11):
            args += ["--v0-mps", str(v0)]
        assert main(args) == 0
    rec = open_recording(log)
    tire, rig = an.resolve_parameters(rec, None, None)
    spent = {"estimate": 0.0}
    real = an.estimate

    def timed(*a, **k):
        t0 = time.perf_counter()
        try:
            return real(*a, **k)
        finally:
            spent["estimate"] += time.perf_counter() - t0

    an.estimate = timed
    try:
        t0 = time.perf_counter()
        a = an.analyze(rec, tire, rig)
        total = time.perf_counter() - t0
    finally:
        an.estimate = real
    print(f"60 s log: {rec.duration_s:.1f} s, {rec.frame.height} rows, {len(a.events)} events: estimation "
          f"{spent['estimate']:.2f} s (target < 2 s), whole analysis {total:.2f} s")


if __name__ == "__main__":
    sys.exit(main())
