"""`rigreplay export` of a 60 s, 1 kHz recording: the time split (decode, model + estimation,
Rerun) and the Rerun part against the same data logged with per-sample ``rr.log`` (the
baseline: ``send.scalars`` swapped for a loop of ``rr.set_time`` + ``rr.log``), in one run.

The recording is made once by the rig simulator (10 braking tests of tire 2 back to back,
~60 s, ring speed at 1 kHz) into bench/.cache/.
Usage: python bench/bench_export.py
"""
from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
SAMPLES = HERE.parent / "sample_logs"


def make_log(path: Path) -> None:
    from rigreplay.models import load_rig, load_tire
    from rigreplay.models.rigtest import RigTestPlan
    from rigreplay.replay.simulator.recording import write_recording

    plans = [RigTestPlan(v0_mps=v) for v in (10, 9, 8, 10, 9, 8, 10, 9, 8, 10)]
    write_recording(path, load_tire(SAMPLES / "tires/tire2.toml"), load_rig(SAMPLES / "rig.toml"),
                    tire_file=SAMPLES / "tires/tire2.toml", rig_file=SAMPLES / "rig.toml", plans=plans, seed=7,
                    test_id=60, mcap_encoding="json")


def per_sample_scalars(stream, rec, path, t_s, values, *, speed_mps=None):
    import rerun as rr

    from rigreplay.replay.rerun_out.layout import SPEED_TIMELINE, TIMELINE, WALL_TIMELINE
    from rigreplay.replay.rerun_out.send import ABSOLUTE_AFTER_S

    t_s = np.asarray(t_s, float)
    values = np.asarray(values, float)
    for i in range(t_s.size):
        rr.set_time(TIMELINE, duration=float(t_s[i]), recording=stream)
        if rec.start_epoch_s > ABSOLUTE_AFTER_S:
            rr.set_time(WALL_TIMELINE, timestamp=rec.start_epoch_s + float(t_s[i]), recording=stream)
        if speed_mps is not None:
            rr.set_time(SPEED_TIMELINE, sequence=int(round(float(np.nan_to_num(speed_mps[i])) * 1000)), recording=stream)
        rr.log(path, rr.Scalars(float(values[i])), recording=stream)


def rerun_seconds(analysis, out: Path) -> float:
    from rigreplay.replay.rerun_out.rrd_file import write_rrd

    return write_rrd(analysis, out)


def main() -> None:
    import rigreplay.replay.rerun_out.send as send
    from rigreplay.decoders.recording import open_recording
    from rigreplay.replay.analysis.analyze import analyze, resolve_parameters

    cache = HERE / ".cache"
    cache.mkdir(exist_ok=True)
    log = cache / "tire2_60s.mcap"
    if not log.exists():
        t0 = time.perf_counter()
        make_log(log)
        print(f"simulated {log.name} in {time.perf_counter() - t0:.0f} s")
    open_recording(log)  # warm caches (numba, imports) outside the timing
    t0 = time.perf_counter()
    rec = open_recording(log)
    t1 = time.perf_counter()
    tire, rig = resolve_parameters(rec, None, None)
    analysis = analyze(rec, tire, rig)
    t2 = time.perf_counter()
    n_samples = sum(t.height for t in rec.series.values())
    with tempfile.TemporaryDirectory() as d:
        ours = min(rerun_seconds(analysis, Path(d) / f"ours{i}.rrd") for i in range(3))
        original = send.scalars
        send.scalars = per_sample_scalars
        try:
            base = rerun_seconds(analysis, Path(d) / "base.rrd")
        finally:
            send.scalars = original
    print(f"recording: {rec.duration_s:.1f} s, {rec.frame.height} ring samples, {n_samples} samples in all "
          f"channels, {len(analysis.events)} events")
    print(f"time split: decode {t1 - t0:.3f} s, model + estimation {t2 - t1:.3f} s, Rerun {ours:.3f} s")
    ratio = base / ours
    print(f"Rerun part: send_columns {ours:.3f} s vs per-sample rr.log {base:.3f} s: ratio {ratio:.0f}x "
          f"({'meets' if ratio >= 50 else 'MISSES'} the 50x target)")


if __name__ == "__main__":
    main()
