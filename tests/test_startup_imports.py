"""Start-up guards: what each command imports, checked in a fresh process's ``sys.modules`` (the
speed itself is bench/bench_startup.py's to measure, never asserted here), and that what
replay/startup.py and decoders/cantools_db.py do to get there changes nothing a caller sees."""
from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from .conftest import SAMPLES

pytestmark = pytest.mark.slow  # (seconds each: the `slow` tier)

# libraries a command must not import unless it uses them
VIEWER_AND_PLOTS = ("rerun", "matplotlib")
CAN_STACK = ("can", "asammdf", "pandas")  # python-can imports asammdf (MF4), which imports pandas
NUMERICAL = ("numpy", "scipy", "numba", "polars")


def _run(code: str, *, env: dict | None = None) -> dict:
    """Run ``code`` in a fresh interpreter; it prints one JSON object last, returned here."""
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=180,
                       env={**os.environ, **(env or {})})
    assert r.returncode == 0, r.stderr[-2000:]
    return json.loads(r.stdout.strip().splitlines()[-1])


def _loaded(names) -> str:
    return f"json.dumps(sorted(m for m in {tuple(names)!r} if m in sys.modules))"


def test_help_and_every_command_module_import_no_library():
    """``rigreplay --help`` builds the parser from every command's module: none imports a
    numerical, CAN, viewer or plotting library at module level (each command imports what it
    uses when it runs)."""
    heavy = NUMERICAL + CAN_STACK + VIEWER_AND_PLOTS + ("cantools",)
    got = _run("import contextlib, io, json, sys\n"
               "from rigreplay.replay import cli\n"
               "import importlib\n"
               "with contextlib.redirect_stdout(io.StringIO()) as out:\n"
               "    rc = cli.main(['--help'])\n"
               "assert rc == 0 and 'COMMAND' in out.getvalue()\n"
               "for m in cli.COMMANDS.values():\n"
               "    importlib.import_module(f'rigreplay.replay.commands.{m}')\n"
               f"print({_loaded(heavy)})")
    assert got == []


def test_analyze_of_a_blf_imports_no_can_stack_viewer_or_plots():
    """The sample BLF analyzed as the CLI does: the compiled reader and cantools' DBC parser
    alone, no python-can (nor asammdf, pandas), no Rerun, no matplotlib."""
    got = _run("import contextlib, io, json, sys\n"
               "from rigreplay.replay.cli import main\n"
               "with contextlib.redirect_stdout(io.StringIO()) as out:\n"
               f"    rc = main(['analyze', {str(SAMPLES / 'tire2_v10.blf')!r}])\n"
               "assert rc == 0 and 'v* measured' in out.getvalue(), out.getvalue()\n"
               f"print({_loaded(CAN_STACK + VIEWER_AND_PLOTS + ('cantools', 'scipy.stats'))})")
    assert got == []


def test_reading_asc_candump_and_mcap_imports_no_python_can():
    """The other formats with a compiled reader (read, not analyzed: the reading is what differs)."""
    logs = [str(SAMPLES / f) for f in ("tire1_v10.asc", "tire1_v10.log", "tire2_v10.mcap", "tire2_v10_rawcan.mcap")]
    got = _run("import json, sys, warnings\n"
               "from rigreplay.decoders.recording import open_recording\n"
               "warnings.simplefilter('ignore')\n"
               f"assert all(open_recording(p).frame.height > 1000 for p in {logs!r})\n"
               f"print({_loaded(CAN_STACK)})")
    assert got == []


def test_the_asc_frame_line_pattern_is_python_cans():
    """fast_can/asc.py's copy of the pattern python-can reads ASC frame lines by."""
    from can.io.asc import ASC_MESSAGE_REGEX

    from rigreplay.decoders.fast_can.asc import PYTHON_CAN_FRAME

    assert (PYTHON_CAN_FRAME.pattern, PYTHON_CAN_FRAME.flags) == (ASC_MESSAGE_REGEX.pattern, ASC_MESSAGE_REGEX.flags)


def test_decode_of_a_blf_imports_neither_scipy_linalg_nor_the_can_stack(tmp_path):
    out = tmp_path / "t.parquet"
    got = _run("import contextlib, io, json, sys\n"
               "from rigreplay.replay.cli import main\n"
               "with contextlib.redirect_stdout(io.StringIO()):\n"
               f"    rc = main(['decode', {str(SAMPLES / 'tire2_v10.blf')!r}, '-o', {str(out)!r}])\n"
               "assert rc == 0\n"
               f"print({_loaded(CAN_STACK + VIEWER_AND_PLOTS + ('scipy.linalg', 'scipy.signal'))})")
    assert got == [] and out.stat().st_size > 0


def test_decode_of_an_mf4_imports_neither_asammdf_nor_the_can_stack(tmp_path):
    """An MF4 of bus logging (python-can's MF4Writer) is read by the direct block reader
    (decoders/fast_can/mf4_blocks.py): no python-can, asammdf or pandas in the decoding process."""
    import can

    mf4, out = tmp_path / "t.mf4", tmp_path / "t.parquet"
    with can.MF4Writer(str(mf4)) as w:
        for m in list(can.LogReader(str(SAMPLES / "tire1_v10.log")))[:20000]:
            w.on_message_received(m)
    got = _run("import contextlib, io, json, sys, warnings\n"
               "warnings.simplefilter('ignore')\n"
               "from rigreplay.replay.cli import main\n"
               "with contextlib.redirect_stdout(io.StringIO()):\n"
               f"    rc = main(['decode', {str(mf4)!r}, '--dbc', {str(SAMPLES / 'rig.dbc')!r}, '-o', {str(out)!r}])\n"
               "assert rc == 0\n"
               f"print({_loaded(CAN_STACK + VIEWER_AND_PLOTS)})")
    assert got == [] and out.stat().st_size > 0


def test_the_dbc_parser_alone_is_the_cantools_a_later_import_gets():
    """decoders/cantools_db: the DBC read without cantools' __init__ (so without python-can);
    a later ``import cantools`` runs it and hands out the very same modules and classes."""
    got = _run("import json, sys\n"
               "from rigreplay.decoders.can_signals import load_dbc\n"
               f"db = load_dbc({str(SAMPLES / 'rig.dbc')!r})\n"
               "before = sorted(m for m in ('cantools', 'can') if m in sys.modules)\n"
               "import cantools\n"
               f"again = cantools.database.load_file({str(SAMPLES / 'rig.dbc')!r})\n"
               "print(json.dumps({'before': before, 'same_class': type(db) is cantools.database.Database,\n"
               "    'same_module': cantools.database is sys.modules['cantools.database'],\n"
               "    'tester': hasattr(cantools, 'tester'), 'version': bool(cantools.__version__),\n"
               "    'messages': [m.name for m in db.messages] == [m.name for m in again.messages],\n"
               "    'parse_error': cantools.database.UnsupportedDatabaseFormatError.__module__}))")
    assert got["before"] == []
    assert got["same_class"] and got["same_module"] and got["tester"] and got["version"] and got["messages"]
    assert got["parse_error"].startswith("cantools.database")


def test_the_cli_process_set_up_keeps_scipy_and_numba_whole():
    """replay/startup.prepare: scipy's functions keep their own docstrings (no array-API table
    parsed in) and compute as ever; scipy.signal comes without scipy.stats, whose one function it
    takes (find_peaks_cwt's) imports it when called; numba finds the BLAS loaded alone (no
    scipy.linalg by a kernel load), a kernel on BLAS (np.dot) runs, a later scipy.linalg is the
    usual one."""
    calls = ("sos = scipy.signal.butter(4, [5, 40], btype='band', fs=1000, output='sos')\n"
             "x = np.sin(np.linspace(0, 20, 500)) + 0.1 * np.cos(np.linspace(0, 300, 500))\n"
             "peaks = scipy.signal.find_peaks_cwt(x, np.arange(5, 20)).tolist()\n")
    got = _run("import json, sys\n"
               "from rigreplay.replay.startup import prepare\n"
               "prepare()\n"
               "import numpy as np\n"
               "from rigreplay.models import kernel\n"
               "kernel.n_states(np.zeros(64))\n"
               "linalg_by_kernels = 'scipy.linalg' in sys.modules\n"
               "from numba import njit\n"
               "dot = njit(lambda a, b: np.dot(a, b))\n"
               "a = np.arange(9.0).reshape(3, 3)\n"
               "dot_ok = bool(np.array_equal(dot(a, a), a @ a))\n"
               "import scipy.linalg, scipy.signal, scipy.optimize\n"
               "stats_by_signal = 'scipy.stats' in sys.modules\n"
               "from scipy.linalg import cython_blas\n"
               + calls +
               "import scipy.stats\n"
               "print(json.dumps({'linalg_by_kernels': linalg_by_kernels, 'dot': dot_ok,\n"
               "    'same_blas': cython_blas is sys.modules['scipy.linalg.cython_blas'],\n"
               "    'expm': float(scipy.linalg.expm(np.zeros((2, 2)))[0, 0]), 'sos': sos.round(12).tolist(),\n"
               "    'stats_by_signal': stats_by_signal, 'peaks': peaks, 'norm': float(scipy.stats.norm.cdf(0.0)),\n"
               "    'doc': scipy.signal.butter.__doc__}))")
    plain = _run("import json\nimport numpy as np\nimport scipy.signal\n" + calls +
                 "print(json.dumps({'sos': sos.round(12).tolist(), 'peaks': peaks, 'doc': scipy.signal.butter.__doc__}))")
    assert not got["linalg_by_kernels"] and got["dot"] and got["same_blas"] and got["expm"] == 1.0
    assert not got["stats_by_signal"] and got["peaks"] == plain["peaks"] and got["norm"] == 0.5
    assert got["sos"] == plain["sos"]
    assert got["doc"].strip().splitlines()[0] == plain["doc"].strip().splitlines()[0]
    assert len(got["doc"]) < len(plain["doc"])  # the table of array libraries is what was left out


def test_blas_runs_on_one_thread_unless_the_user_says(monkeypatch):
    code = ("import json, os\nfrom rigreplay.replay.startup import single_threaded_blas\n"
            "single_threaded_blas()\nprint(json.dumps(os.environ['OPENBLAS_NUM_THREADS']))")
    monkeypatch.delenv("OPENBLAS_NUM_THREADS", raising=False)
    assert _run(code) == "1"
    assert _run(code, env={"OPENBLAS_NUM_THREADS": "3"}) == "3"


def test_numpy_in_a_cli_process_gives_no_huge_page_advice_unless_the_user_says(monkeypatch):
    """After the CLI's set-up numpy no longer madvises huge pages for large arrays (numpy's own
    switch, read back from numpy: ``_set_madvise_hugepage`` returns the setting it replaces);
    NUMPY_MADVISE_HUGEPAGE=1 in the user's environment is kept."""
    code = ("import json\nfrom rigreplay.replay.startup import prepare\nprepare()\n"
            "from numpy._core import multiarray\n"
            "print(json.dumps(bool(multiarray._set_madvise_hugepage(True))))")
    monkeypatch.delenv("NUMPY_MADVISE_HUGEPAGE", raising=False)
    assert _run(code) is False
    assert _run(code, env={"NUMPY_MADVISE_HUGEPAGE": "1"}) is True
