"""`rigreplay batch` over 20 logs with 1 and with 2 local worker processes: the speed-up
(this machine has 2 cores). The logs are 20 copies of the 60 s, 1 kHz rig recording of
bench_export.py (10 braking tests each; made once into bench/.cache/), in a temporary
folder; --force so every run analyses everything. Worker start-up (imports, numba caches,
~2 s per process) is included: it is what a user waits for.
Usage: python bench/bench_batch.py
"""
from __future__ import annotations

import shutil
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
SAMPLES = HERE.parent / "sample_logs"


def main() -> None:
    from bench_export import make_log

    from rigreplay.replay.batch import BatchOptions, run_batch

    src = HERE / ".cache" / "tire2_60s.mcap"
    if not src.exists():
        src.parent.mkdir(exist_ok=True)
        make_log(src)
    opt = BatchOptions(tire=str(SAMPLES / "tires/tire2.toml"), rig=str(SAMPLES / "rig.toml"))
    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        logs = d / "logs"
        logs.mkdir()
        for i in range(20):
            shutil.copy(src, logs / f"test{i:02d}.mcap")
        times = {}
        for workers in (1, 2):
            t0 = time.perf_counter()
            res = run_batch([str(logs)], d / f"out{workers}", opt=opt, workers=workers, force=True, progress=False)
            times[workers] = time.perf_counter() - t0
            assert res.analysed == 20 and len(res.rows) == 200, (res.analysed, len(res.rows))
        same = (d / "out1" / "summary.csv").read_bytes() == (d / "out2" / "summary.csv").read_bytes()
        print(f"20 logs x 64 s (200 events): 1 worker {times[1]:.1f} s, 2 workers {times[2]:.1f} s: "
              f"speed-up {times[1] / times[2]:.2f}x (identical tables: {same})")


if __name__ == "__main__":
    main()
