"""`rigreplay batch` over 20 logs with 1 and with 2 local worker processes: the speed-up
(this machine has 2 cores). The logs are 20 copies of the 60 s, 1 kHz rig recording of
bench_export.py (10 braking tests each; made once into bench/.cache/), in a temporary
folder; --force so every run analyzes everything. Worker start-up (imports, numba caches,
~2 s per process) is included: it is what a user waits for.
Then 500 small logs (copies of sample_logs/tire2_v10.blf, 6.6 s, one braking test, with its
manifest, DBC and parameter files) with 2 workers: throughput in logs/s, the peak memory of a
worker process (RUSAGE_CHILDREN: the largest) and of the client.
Usage: python bench/bench_batch.py [--small N] [--skip-large]
"""
from __future__ import annotations

import argparse
import resource
import shutil
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
SAMPLES = HERE.parent / "sample_logs"


def many_small(n: int) -> None:
    from rigreplay.replay.batch import run_batch

    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        logs = d / "logs"
        (logs / "tires").mkdir(parents=True)
        for f in ("rig.dbc", "rig.toml", "tires/tire2.toml"):
            shutil.copy(SAMPLES / f, logs / f)
        for i in range(n):
            for suffix in ("", ".manifest.json"):
                shutil.copy(SAMPLES / f"tire2_v10.blf{suffix}", logs / f"t{i:04d}.blf{suffix}")
        t0 = time.perf_counter()
        res = run_batch([str(logs)], d / "out", workers=2, force=True, progress=False)
        dt = time.perf_counter() - t0
        assert res.analyzed == n and len(res.rows) == n, (res.analyzed, len(res.rows))
        worker_mb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
        client_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        print(f"{n} small logs, 2 workers: {dt:.1f} s, {n / dt:.1f} logs/s; peak RSS of a worker {worker_mb:.0f} MB, "
              f"of the client {client_mb:.0f} MB")
        analysis_s, outputs_s = res.seconds  # issue #38: the outputs phase shorter than the analysis
        print(f"  phases: analysis {analysis_s:.1f} s, outputs {outputs_s:.1f} s "
              f"({'shorter' if outputs_s < analysis_s else 'LONGER'} than the analysis)")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--small", type=int, default=500, help="how many small logs (0: none)")
    ap.add_argument("--skip-large", action="store_true", help="only the small logs")
    args = ap.parse_args()
    if not args.skip_large:
        large()
    if args.small:
        many_small(args.small)


def large() -> None:
    from bench_export import make_log

    from rigreplay.replay.batch import BatchOptions, run_batch

    src = HERE / ".cache" / "tire2_60s.mcap"
    if not src.exists():
        src.parent.mkdir(exist_ok=True)
        make_log(src)
    opt = BatchOptions(tire=str(SAMPLES / "tires/tire2.toml"), rig=str(SAMPLES / "rig.toml"))
    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        # the recording's metadata names its tire and rig files relative to bench/.cache/
        # (../../sample_logs/...): the copies keep that layout
        logs = d / "x" / "logs"
        logs.mkdir(parents=True)
        shutil.copytree(SAMPLES / "tires", d / "sample_logs" / "tires")
        shutil.copy(SAMPLES / "rig.toml", d / "sample_logs" / "rig.toml")
        for i in range(20):
            shutil.copy(src, logs / f"test{i:02d}.mcap")
        times = {}
        for workers in (1, 2):
            t0 = time.perf_counter()
            res = run_batch([str(logs)], d / f"out{workers}", opt=opt, workers=workers, force=True, progress=False)
            times[workers] = time.perf_counter() - t0
            assert res.analyzed == 20 and len(res.rows) == 200, (res.analyzed, len(res.rows))
        same = (d / "out1" / "summary.csv").read_bytes() == (d / "out2" / "summary.csv").read_bytes()
        print(f"20 logs x 64 s (200 events): 1 worker {times[1]:.1f} s, 2 workers {times[2]:.1f} s: "
              f"speed-up {times[1] / times[2]:.2f}x (identical tables: {same})")


if __name__ == "__main__":
    main()
