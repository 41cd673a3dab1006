"""What users install: build the wheel, check it holds every package and data file of the tree,
install it (no editable tree) into a clean venv, and run analyze, export, report, batch and fit on a sample log from another working directory,
checking that each exits 0 and writes its outputs.

    python .ci/wheel_check.py [--deps-from SITE_PACKAGES]

The clean venv takes its third-party dependencies from the project's .venv (a .pth line naming
its site-packages: that directory's own .pth files, the editable install's among them, are
not processed), so the check costs seconds, not a second download of every dependency; it
still runs `pip check`, which fails when the wheel declares a requirement that is not met.

The venv is kept between runs (``.venv/wheel-check/``; ``--fresh``: a temporary one) and the wheel
reinstalled into it each time: numba compiles the installed kernels once (~30 s), not on every
run. numba keys its cache on each source file's path and (mtime, size); pip writes every file
with the time of the install, so after it the installed ``.py`` files get an mtime derived from
their content: a file whose bytes did not change keeps its compiled kernels, a changed one is
compiled again, as on a user's first run.
"""
from __future__ import annotations

import argparse
import hashlib
import os
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import time
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SAMPLES = ROOT / "sample_logs"
KEPT = ROOT / ".venv" / "wheel-check"  # the venv and numba's cache of its kernels, kept between runs


def run(cmd: list[str], cwd: Path, env: dict | None = None) -> None:
    t0 = time.perf_counter()
    res = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, env=env)
    if res.returncode != 0:
        sys.exit(f"wheel check: {' '.join(map(str, cmd))} exited {res.returncode}\n{res.stdout[-2000:]}"
                 f"\n{res.stderr[-4000:]}")
    print(f"  ok {time.perf_counter() - t0:5.1f} s  {' '.join(Path(c).name if '/' in c else c for c in map(str, cmd))}")


def build_wheel(out_dir: Path) -> Path:
    """The wheel as a fresh clone builds it: from a copy of the files git tracks (or would: new
    files not ignored), never from the work tree, whose egg-info (an editable install writes one)
    lists files that setuptools would then ship even if the package configuration lost them."""
    src = out_dir / "src"
    files = subprocess.run(["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"], cwd=ROOT,
                           check=True, capture_output=True).stdout.decode().split("\0")
    for rel in filter(None, files):
        if (ROOT / rel).is_file():
            (src / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / rel, src / rel)
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(out_dir), str(src)], check=True,
                   capture_output=True)
    (whl,) = out_dir.glob("rigreplay-*.whl")
    return whl


PACKAGES = ("models", "decoders", "replay")  # the package's three roots (rigreplay.<root>)


def missing_from(whl: Path) -> set[str]:
    """The files the wheel lacks: every folder with an __init__.py below the three roots is a
    package in it, with every data file the packages hold (a package left out of a hand-written
    list broke ``report`` and ``batch`` once), and its entry points."""
    names = set(zipfile.ZipFile(whl).namelist())
    want = {"rigreplay/" + f.relative_to(ROOT).as_posix() for pkg in PACKAGES for f in (ROOT / pkg).rglob("*")
            if f.is_file() and "__pycache__" not in f.relative_to(ROOT).parts and (f.parent / "__init__.py").exists()}
    lost = want - names
    if not any(n.endswith("entry_points.txt") for n in names):
        lost.add("entry_points.txt")
    return lost


def stamp_by_content(whl: Path, site: Path) -> None:
    """Each installed .py file's mtime from its bytes (numba's cache key is path, mtime, size)."""
    with zipfile.ZipFile(whl) as z:
        for name in z.namelist():
            if name.endswith(".py"):
                path = site / name
                t = int.from_bytes(hashlib.sha1(path.read_bytes()).digest()[:4], "big")
                os.utime(path, (t, t))


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--deps-from", type=Path, default=Path(sysconfig.get_paths()["purelib"]),
                    help="site-packages holding the dependencies (default: this interpreter's)")
    ap.add_argument("--fresh", action="store_true",
                    help="a new venv and numba cache in a temporary folder (every kernel compiled, ~30 s more)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="rigreplay-wheel-") as tmp:
        tmp = Path(tmp)
        kept = tmp / "kept" if args.fresh else KEPT
        wheels, venv, work = tmp / "dist", kept / "venv", tmp / "work"
        work.mkdir()
        env = {**os.environ, "NUMBA_CACHE_DIR": str(kept / "numba")}
        t0 = time.perf_counter()
        whl = str(build_wheel(wheels))
        lost = missing_from(Path(whl))  # a clean copy: the work tree's egg-info would hide a loss
        if lost:
            sys.exit(f"wheel check: the wheel lacks {len(lost)} file(s) of the tree: {', '.join(sorted(lost)[:10])}")
        print(f"  ok {time.perf_counter() - t0:5.1f} s  built {Path(whl).name} from a clean copy of the tree, "
              "every package and data file in it")
        py = venv / "bin" / "python"
        if not py.exists():
            run([sys.executable, "-m", "venv", "--without-pip", str(venv)], tmp)
        site = Path(subprocess.check_output([py, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                                            text=True).strip())
        (site / "_rigreplay_deps.pth").write_text(str(args.deps_from) + "\n")
        run([sys.executable, "-m", "pip", "--python", str(py), "install", "--no-deps", "--force-reinstall", "-q",
             whl], tmp)
        stamp_by_content(Path(whl), site)
        run([sys.executable, "-m", "pip", "--python", str(py), "check"], tmp)
        where = subprocess.check_output([py, "-c", "import rigreplay.replay as r; print(r.__file__)"], cwd=work,
                                        text=True).strip()
        if not where.startswith(str(site)):
            sys.exit(f"wheel check: rigreplay was imported from {where}, not from the installed wheel")
        exe = str(venv / "bin" / "rigreplay")
        log = str(SAMPLES / "tire2_v10.blf")
        run([exe, "analyze", log, "--json"], work, env)
        run([exe, "export", log, "-o", "out/t.rrd"], work, env)
        run([exe, "report", log, "-o", "out/r.html"], work, env)
        run([exe, "batch", log, str(SAMPLES / "tire1_v10.asc"), "-o", "out/batch", "--workers", "1"], work, env)
        run([exe, "fit", log, "--tire", str(SAMPLES / "tires/tire2.toml"), "--rig", str(SAMPLES / "rig.toml"),
             "-o", "out/fitted.toml"], work, env)
        expected = ["out/t.rrd", "out/r.html", "out/fitted.toml", "out/batch/summary.parquet", "out/batch/summary.csv",
                    "out/batch/report.md", "out/batch/report.html", "out/batch/comparison.rrd"]
        missing = [p for p in expected if not (work / p).is_file() or (work / p).stat().st_size == 0]
        if missing:
            sys.exit(f"wheel check: missing or empty outputs: {', '.join(missing)}")
        print(f"wheel check: {Path(whl).name} installed and ran every command; {len(expected)} outputs written")
    return 0


if __name__ == "__main__":
    sys.exit(main())
