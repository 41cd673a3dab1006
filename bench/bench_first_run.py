"""The first run after a wheel install: ``rigreplay export`` of the sample log, first and second
time, in a clean venv, for the wheel ``make wheel`` builds (its numba kernels compiled in,
.ci/build_wheel.py) and, as the baseline in the same run, the plain wheel ``pip wheel`` makes
(every kernel compiled on the first run). Target (issue #37): first <= 2x warm.

The venvs take their third-party packages from this interpreter's site-packages (a .pth line,
as the wheel check does); numba's cache is wherever the install puts it (NUMBA_CACHE_DIR unset,
a fresh XDG_CACHE_HOME), as on a user's machine.

Usage: python bench/bench_first_run.py
"""
from __future__ import annotations

import os
import subprocess
import sys
import sysconfig
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / ".ci"))

import build_wheel  # noqa: E402


def timed_export(venv: Path, work: Path, env: dict) -> float:
    work.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    res = subprocess.run([venv / "bin" / "rigreplay", "export", str(ROOT / "sample_logs" / "tire2_v10.blf"),
                          "-o", "t.rrd"], cwd=work, env=env, capture_output=True, text=True)
    took = time.perf_counter() - t0
    if res.returncode != 0:
        sys.exit(f"bench_first_run: export failed\n{res.stderr[-3000:]}")
    return took


def main() -> int:
    deps = Path(sysconfig.get_paths()["purelib"])
    rows = {}
    with tempfile.TemporaryDirectory(prefix="rigreplay-first-run-") as tmp:
        tmp = Path(tmp)
        for kind, plain in (("plain wheel (baseline)", True), ("make wheel (kernels shipped)", False)):
            out = tmp / kind.split()[0]
            t0 = time.perf_counter()
            build_wheel.main(["-o", str(out), *(["--plain"] if plain else [])])
            built_s = time.perf_counter() - t0
            (whl,) = out.glob("*.whl")
            venv = tmp / f"venv-{out.name}"
            build_wheel.scratch_install(whl, venv, deps)
            env = {k: v for k, v in os.environ.items() if not k.startswith("NUMBA_CACHE")}
            env["XDG_CACHE_HOME"] = str(tmp / f"xdg-{out.name}")
            first = timed_export(venv, tmp / f"work-{out.name}-1", env)
            second = timed_export(venv, tmp / f"work-{out.name}-2", env)
            rows[kind] = (built_s, first, second)
    print(f"{'wheel':32s} {'build s':>8s} {'first s':>8s} {'warm s':>8s} {'first/warm':>11s}")
    for kind, (built_s, first, second) in rows.items():
        print(f"{kind:32s} {built_s:8.1f} {first:8.2f} {second:8.2f} {first / second:10.1f}x")
    (_, base_first, _), (_, ours_first, ours_warm) = rows.values()
    verdict = "meets" if ours_first <= 2 * ours_warm else "MISSES"
    print(f"first export after install: {ours_first:.2f} s shipped vs {base_first:.2f} s plain, "
          f"ratio {base_first / ours_first:.1f}x; first/warm {ours_first / ours_warm:.1f}x ({verdict} the <= 2x target)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
