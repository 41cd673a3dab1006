"""The model alongside on logs without a sidewall-twist channel (``bench/id_matrix.py``): the
RMS error of the predicted ring speed over the first second after lock against the measured
signal's RMS, per case (target: <= 30 % in every case), with the brake applied as a ramp, a
step and an exponential build-up. The seed from the first cycles (lock_state.py) is compared
with the equilibrium seed (the state at lock taken as the locked equilibrium plus the
measured ring and hub speed: what the model alongside did before), in the same process.

    .venv/bin/python bench/bench_alongside.py [--replicas N] [--folder DIR]
"""
from __future__ import annotations

import argparse
import sys
import time
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import id_matrix as im  # noqa: E402

TARGET = 0.30


def ratio(run, frame, ev) -> tuple[float, float]:
    t = frame["t_s"].to_numpy()[ev.i_rest:ev.i_end]
    ring = frame["ring_speed_radps"].to_numpy()[ev.i_rest:ev.i_end]
    m = (t - t[0] <= 1.0) & np.isfinite(ring)
    pred = np.where(np.isfinite(run.ring_speed_radps[m]), run.ring_speed_radps[m], 0.0)
    err = float(np.sqrt(np.mean((pred - ring[m]) ** 2)))
    return err, float(np.sqrt(np.mean(ring[m] ** 2)))


def foreign_corpora() -> list[float]:
    """The ratio on every log of the corpora our simulator did not write (bench/foreign.py; true tire files)."""
    import foreign
    from rigreplay.decoders.recording import open_recording
    from rigreplay.models import load_rig, load_tire
    from rigreplay.replay.analysis.events import find_events
    from rigreplay.replay.analysis.model_alongside import run_alongside

    out = []
    for title, cases in foreign.corpora():
        print(f"\n== {title}\n{'case':44s} {'signal':>7s} {'err':>6s} {'ratio':>6s} {'rest - truth [ms]':>18s}")
        for c in cases:
            rec = open_recording(c.log, dbc=c.dbc, channels=c.channels)
            tire, rig = load_tire(c.tire), load_rig(c.rig)
            for ev in find_events(rec):
                err, sig = ratio(run_alongside(tire, rig, rec.frame, ev.i_rest, ev.i_end), rec.frame, ev)
                out.append(err / sig)
                print(f"{c.name:44s} {sig:7.3f} {err:6.3f} {err / sig:6.2f} "
                      f"{1e3 * (ev.t_rest_s - c.lock_time_s):18.1f}")
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--replicas", type=int, default=1)
    ap.add_argument("--folder", type=Path, default=Path("out/id_matrix"))
    args = ap.parse_args(argv)
    warnings.simplefilter("ignore")
    from rigreplay.decoders.recording import open_recording
    from rigreplay.models import load_rig, load_tire
    from rigreplay.replay.analysis.analyze import DEFAULT_OPTIONS
    from rigreplay.replay.analysis.events import find_events
    from rigreplay.replay.analysis.model_alongside import run_alongside

    ours, base = DEFAULT_OPTIONS.model, replace(DEFAULT_OPTIONS.model, seed_window_s=0.004, seed_refine=False)
    foreign_ratios = foreign_corpora()
    print(f"\n== the project's simulator (bench/id_matrix.py)\n{'case':44s} {'signal':>7s} {'err':>6s} {'ratio':>6s}   "
          f"{'linear-only':>11s} {'equilibrium seed':>16s}")
    ratios, t_ours = [], 0.0
    for g in im.groups(args.replicas):
        for c in g.cases:
            log = im.make(c, args.folder)
            tire_f, rig_f, cmap = im.files(c, args.folder)
            tire, rig = load_tire(tire_f), load_rig(rig_f)
            rec = open_recording(log, channels=cmap)
            assert "ring_twist_rad" not in rec.frame.columns
            for ev in find_events(rec):
                t0 = time.perf_counter()
                run = run_alongside(tire, rig, rec.frame, ev.i_rest, ev.i_end, ours)
                t_ours += time.perf_counter() - t0
                err, sig = ratio(run, rec.frame, ev)
                lin = ratio(run_alongside(tire, rig, rec.frame, ev.i_rest, ev.i_end,
                                          replace(ours, seed_refine=False)), rec.frame, ev)
                eq = ratio(run_alongside(tire, rig, rec.frame, ev.i_rest, ev.i_end, base), rec.frame, ev)
                ratios.append(err / sig)
                print(f"{c.name:44s} {sig:7.3f} {err:6.3f} {err / sig:6.2f}   {lin[0] / lin[1]:11.2f} "
                      f"{eq[0] / eq[1]:16.2f}")
    r = np.array(ratios)
    print(f"\n{r.size} events: ratio median {np.median(r):.3f}, 90th percentile {np.percentile(r, 90):.3f}, "
          f"max {r.max():.3f}; <= {TARGET:.0%}: {int((r <= TARGET).sum())}/{r.size} "
          f"({'meets' if (r <= TARGET).all() else 'MISSES'} the target); model alongside {t_ours / r.size:.2f} s/event")
    fr = np.array(foreign_ratios)
    if fr.size:
        print(f"corpora not ours: {fr.size} events, ratio median {np.median(fr):.3f}, max {fr.max():.3f}; <= {TARGET:.0%}: "
              f"{int((fr <= TARGET).sum())}/{fr.size} ({'meets' if (fr <= TARGET).all() else 'MISSES'} the target)")
    return 0 if (r <= TARGET).all() and (fr <= TARGET).all() else 1


if __name__ == "__main__":
    sys.exit(main())
