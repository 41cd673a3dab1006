"""Start-up: --version, and the one-line notice when numba compiles (never when the cache is warm)."""
from __future__ import annotations

import subprocess
import sys

import pytest

pytestmark = pytest.mark.slow  # (seconds each: the `slow` tier)


def test_version_names_the_rerun_sdk_the_rrd_files_are_for(capsys):
    from importlib.metadata import version

    from rigreplay.replay.cli import main

    try:
        main(["--version"])
    except SystemExit as exc:
        assert exc.code == 0
    out = capsys.readouterr().out
    assert out.startswith("rigreplay ") and f"rerun-sdk {version('rerun-sdk')}" in out


def test_a_compilation_prints_one_notice_and_a_cache_hit_none():
    """A fresh njit function with no cache compiles (one notice, once); the project's cached kernels,
    warm after the first test run, print nothing."""
    code = (
        "import sys\n"
        "from rigreplay.models.jit_cache import announce_compiling, MESSAGE\n"
        "announce_compiling()\n"
        "from numba import njit\n"
        "f = njit(lambda x: x + 1)\n"
        "f(1); g = njit(lambda x: x * 2); g(2)\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stderr.count("compiling the numerical kernels") == 1
    warm = "from rigreplay.models import kernel; kernel.stribeck(1.0, 1.0, 0.6, 10.0, 0.75); kernel.stribeck(2.0, 1.0, 0.6, 10.0, 0.75)"
    subprocess.run([sys.executable, "-c", warm], capture_output=True, text=True, timeout=300)  # fills the cache
    r = subprocess.run([sys.executable, "-c", warm], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and "compiling" not in r.stderr


def test_the_program_ends_without_teardown_but_says_everything_and_its_exit_code(tmp_path):
    """``cli.entry`` (the console script, ``python -m``) skips the interpreter's teardown: what a
    command prints is all there, its exit code is main's, and an output file is complete."""
    import json

    from .conftest import SAMPLES

    cmd = [sys.executable, "-m", "rigreplay.replay.cli"]
    ok = subprocess.run([*cmd, "analyze", str(SAMPLES / "tire2_two_events.blf"), "--json"], capture_output=True,
                        text=True, timeout=300)
    assert ok.returncode == 0 and len(json.loads(ok.stdout)["events"]) == 2  # the whole JSON, parsed
    bad = subprocess.run([*cmd, "analyze", str(tmp_path / "missing.blf")], capture_output=True, text=True, timeout=300)
    assert bad.returncode == 1 and bad.stderr.strip().startswith("error: ") and "missing.blf" in bad.stderr
    out = tmp_path / "t.csv"
    made = subprocess.run([*cmd, "decode", str(SAMPLES / "tire2_v10.blf"), "-o", str(out)], capture_output=True,
                          text=True, timeout=300)
    import polars as pl

    assert made.returncode == 0 and pl.read_csv(out).height > 6000
