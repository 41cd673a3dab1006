"""The wheel users install, with its numba kernels compiled in (``make wheel``).

    python .ci/build_wheel.py [-o DIR] [--plain] [--deps-from SITE_PACKAGES]

1. builds the wheel from a clean copy of the tree (``wheel_check.build_wheel``);
2. installs it into a scratch venv (the dependencies from this interpreter's site-packages,
   by a .pth line, as the wheel check does) and runs ``rigreplay.replay.precompile`` there,
   from another folder, so numba compiles every kernel and caches it in each installed
   package's ``__pycache__`` (for numba's generic CPU: replay/startup.py ``portable_kernels``);
3. adds those ``*.nbi``/``*.nbc`` files to the wheel, with their RECORD lines.

An installed wheel then loads its kernels on the first run instead of compiling them for
half a minute: numba stamps each cache index with the source file's content hash (not its
path or mtime), keys the entries on the CPU name and features (generic here) and on numba's
version, so they are used wherever the same sources run on the same numba; anywhere else they
are compiled once, as before. A read-only install seeds the user's cache folder from them
(models/jit_cache.py). ``--plain`` stops after step 1 (the wheel as ``pip wheel`` makes it).
"""
from __future__ import annotations

import argparse
import base64
import csv
import hashlib
import io
import os
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import time
import zipfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from wheel_check import ROOT, SAMPLES, build_wheel  # noqa: E402

KERNEL_SUFFIXES = (".nbi", ".nbc")


def scratch_install(whl: Path, venv: Path, deps_from: Path) -> Path:
    """``whl`` installed (no dependencies) into a new venv that sees ``deps_from``; its site-packages."""
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    py = venv / "bin" / "python"
    site = Path(subprocess.check_output([py, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                                        text=True).strip())
    (site / "_rigreplay_deps.pth").write_text(f"{deps_from}\n")
    subprocess.run([sys.executable, "-m", "pip", "--python", str(py), "install", "--no-deps", "--no-compile", "-q",
                    str(whl)], check=True, capture_output=True)
    return site


def compile_kernels(venv: Path, work: Path) -> None:
    env = {k: v for k, v in os.environ.items() if not k.startswith("NUMBA_CACHE")}  # into the package, not elsewhere
    res = subprocess.run([venv / "bin" / "python", "-m", "rigreplay.replay.precompile", "--samples", str(SAMPLES)],
                         cwd=work, env=env, capture_output=True, text=True)
    if res.returncode != 0:
        sys.exit(f"build_wheel: precompile failed ({res.returncode})\n{res.stdout[-2000:]}\n{res.stderr[-4000:]}")


def _record_line(name: str, data: bytes) -> list[str]:
    digest = base64.urlsafe_b64encode(hashlib.sha256(data).digest()).rstrip(b"=").decode()
    return [name, f"sha256={digest}", str(len(data))]


def add_kernels(whl: Path, site: Path, out: Path) -> int:
    """A copy of ``whl`` at ``out`` holding every kernel file under ``site/rigreplay``; how many."""
    kernels = sorted(p for p in (site / "rigreplay").rglob("*") if p.suffix in KERNEL_SUFFIXES
                     and p.parent.name == "__pycache__")
    with zipfile.ZipFile(whl) as src, zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as dst:
        record_name = next(n for n in src.namelist() if n.endswith(".dist-info/RECORD"))
        rows = [r for r in csv.reader(io.StringIO(src.read(record_name).decode())) if r and r[0] != record_name]
        for info in src.infolist():
            if info.filename != record_name:
                dst.writestr(info, src.read(info.filename))
        for path in kernels:
            name = path.relative_to(site).as_posix()
            data = path.read_bytes()
            dst.writestr(name, data)
            rows.append(_record_line(name, data))
        buf = io.StringIO()
        csv.writer(buf, lineterminator="\n").writerows([*rows, [record_name, "", ""]])
        dst.writestr(record_name, buf.getvalue())
    return len(kernels)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("-o", "--out-dir", type=Path, default=ROOT / "dist", help="where the wheel goes (default dist/)")
    ap.add_argument("--plain", action="store_true", help="the wheel without compiled kernels")
    ap.add_argument("--deps-from", type=Path, default=Path(sysconfig.get_paths()["purelib"]),
                    help="site-packages holding the dependencies (default: this interpreter's)")
    args = ap.parse_args(argv)
    args.out_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="rigreplay-build-") as tmp:
        tmp = Path(tmp)
        t0 = time.perf_counter()
        whl = build_wheel(tmp / "dist")
        final = args.out_dir / whl.name
        part = final.with_name(f".{final.name}.part")  # never a half-written wheel under its name
        if args.plain:
            shutil.copyfile(whl, part)
            os.replace(part, final)
            print(f"built {final} ({time.perf_counter() - t0:.0f} s, no compiled kernels)")
            return 0
        site = scratch_install(whl, tmp / "venv", args.deps_from)
        (tmp / "work").mkdir()
        compile_kernels(tmp / "venv", tmp / "work")
        n = add_kernels(whl, site, part)
        os.replace(part, final)
    print(f"built {final} with {n} compiled kernel files ({time.perf_counter() - t0:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
