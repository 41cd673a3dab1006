from __future__ import annotations

import os
from pathlib import Path

# as in the CLI's own processes (replay/startup.py), set before numpy loads: OpenBLAS on one thread
# (the analysis' linear algebra is on matrices of a few rows; two test workers each waking a BLAS
# thread pool on 2 cores only wait on each other), no huge-page advice for large arrays, and numba's
# kernels for its generic CPU (the ones `make setup` compiled and the CLI's subprocesses load)
os.environ.setdefault("NUMBA_CPU_NAME", "generic")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("NUMPY_MADVISE_HUGEPAGE", "0")

from rigreplay.replay.startup import frozen_library_imports  # noqa: E402

frozen_library_imports()  # as the CLI: numba, polars, scipy ... imported without collections, then frozen

import pytest

ROOT = Path(__file__).resolve().parents[1]
SAMPLES = ROOT / "sample_logs"
EXTERNAL = ROOT.parent / "shared" / "external"


@pytest.fixture(scope="session")
def tire1():
    from rigreplay.models import load_tire

    return load_tire(SAMPLES / "tires/tire1.toml")


@pytest.fixture(scope="session")
def tire2():
    from rigreplay.models import load_tire

    return load_tire(SAMPLES / "tires/tire2.toml")


@pytest.fixture(scope="session")
def rig():
    from rigreplay.models import load_rig

    return load_rig(SAMPLES / "rig.toml")


@pytest.fixture(scope="session")
def rigid_rig(rig):
    import dataclasses

    return dataclasses.replace(rig, suspension="rigid")


def external(sub: str) -> Path:
    path = EXTERNAL / sub
    if not path.exists():
        pytest.skip(f"../shared/external/{sub} is not present on this machine")
    return path


@pytest.fixture(scope="session")
def tire2_analysis():
    """The sample log tire2_v10.blf analyzed once for the whole session (shared by the tests
    that only read an analysis)."""

    from rigreplay.decoders.recording import open_recording
    from rigreplay.replay.analysis.analyze import analyze, resolve_parameters

    rec = open_recording(SAMPLES / "tire2_v10.blf")
    tire, rig = resolve_parameters(rec, None, None)
    return analyze(rec, tire, rig)


INDEP_FOLDER = ROOT / "out" / "indep_corpus"  # the benches' copy of bench/indep_sim.py's corpus (bench/foreign.py)


def indep_cases(*names: str) -> Path:
    """The folder of the independent generator's corpus with these cases of its matrix in it:
    the benches' copy, shared by every test worker and kept between runs (``indep_sim.generate``
    writes a case once, newer than the generator, the workers taking turns); read it, never change it."""
    import sys

    sys.path.insert(0, str(ROOT / "bench"))
    import indep_sim

    return indep_sim.generate(INDEP_FOLDER, only=list(names), workers=1)


def _simulated(tmp_path_factory, name: str, *args: str) -> Path:
    from rigreplay.replay.cli import main

    out = tmp_path_factory.mktemp("simulated") / name
    assert main(["simulate", "--tire", str(SAMPLES / "tires/tire2.toml"), "--rig", str(SAMPLES / "rig.toml"),
                 "-o", str(out), *args]) == 0
    return out


@pytest.fixture(scope="session")
def multi_event_blf(tmp_path_factory) -> Path:
    """Two events of tire 2 with 30 s at rest after each (~71 s, ~50 containers), simulated once
    for the session (the spans tests read it whole, in spans and in groups). Read it, never change it."""
    return _simulated(tmp_path_factory, "multi.blf", "--rest-s", "30", "--v0-mps", "10", "--v0-mps", "9")


@pytest.fixture(scope="session")
def simulated_mf4(tmp_path_factory) -> Path:
    """The simulator's default test of tire 2 written as MF4 (python-can's MF4Writer: ~2 s), once
    for the session. Read it, never change it."""
    return _simulated(tmp_path_factory, "t.mf4")


# The `slow` tier is marked on the tests themselves (``@pytest.mark.slow``, or ``pytestmark`` for a
# module of them): `pytest -m "not slow"` is the inner loop, `make test` runs all. A test left
# unmarked that takes longer than UNMARKED_LIMIT_S (see _limit_s) is named at the session's end
# (pytest_sessionfinish): mark it, or make it faster. Speed is measured, not asserted: the run fails
# on it only with RIGREPLAY_TIMING_GUARD=strict (`make quick`, on a machine left alone); a fresh
# clone's first run under load took 17.9 s for a 1 s test beside the bounds-checked compile.
# The limit grows with the workers beyond the cores (3 workers on 2 cores: each test's wall time is
# longer by about that much). RIGREPLAY_TIMING_GUARD=0 turns it off (a suite run inside a test,
# under numba's bounds checks, is slow by design).
UNMARKED_LIMIT_S = 2.0
_unmarked_slow: dict[str, float] = {}


def _limit_s(config) -> float:
    """The limit for this run: 2 s on the inner loop's cores; more with more workers than cores,
    and 3x when the slow tests run beside (a browser, compiles, a cluster: the CPU they take is the
    fast tests' wall time, and a red CI for a 1 s test that took 3 s is worth nothing)."""
    workers = getattr(config.option, "numprocesses", None) or 1
    workers = workers if isinstance(workers, int) else (os.cpu_count() or 1)
    beside_slow = "not slow" not in (getattr(config.option, "markexpr", "") or "")
    return UNMARKED_LIMIT_S * max(1.0, workers / (os.cpu_count() or 1)) * (3.0 if beside_slow else 1.0)


def pytest_runtest_logreport(report):
    if report.when == "call" and report.passed and "slow" not in report.keywords \
            and report.duration > UNMARKED_LIMIT_S:
        _unmarked_slow[report.nodeid] = report.duration


def pytest_sessionfinish(session, exitstatus):
    if hasattr(session.config, "workerinput") or os.environ.get("RIGREPLAY_TIMING_GUARD") == "0":
        return  # an xdist worker (the controller hears every report and judges), or a run told not to
    limit = _limit_s(session.config)
    over = {k: v for k, v in _unmarked_slow.items() if v > limit}
    if over and exitstatus == 0:
        strict = os.environ.get("RIGREPLAY_TIMING_GUARD") == "strict"
        lines = "\n".join(f"  {v:.1f} s  {k}" for k, v in sorted(over.items(), key=lambda kv: -kv[1]))
        print(f"\n{'error' if strict else 'note'}: tests over {limit:.1f} s without @pytest.mark.slow (mark them, "
              f"or make them faster):\n{lines}")
        if strict:
            session.exitstatus = 1


# the longest tests (tens of seconds: a browser, a cluster, processes on a bus, the native viewer,
# the fault battery): run first, so that with `make test`'s workers the others take the many short ones
# beside them instead of one worker finishing a long test alone at the end (`make test` runs
# `--dist worksteal`: a worker that runs out takes the not-yet-run tests off the other's queue;
# `load` handed them out in fixed rounds, and one worker often stood idle at the end: 136 -> 115 s)
FIRST = (
    "tests/web/test_web_viewer.py::",
    "tests/replay/test_dask_cluster.py::",
    "tests/replay/test_live.py::test_play_and_live_across_processes",
    "tests/test_faults.py::test_r2_bench_faults",
    "tests/web/test_native_viewer.py::",
    # on a fresh clone it writes the independent generator's whole corpus (~30 s): a case at a time,
    # so the tests that need a case or two take their turn beside it (tests/conftest.py indep_cases)
    "tests/replay/test_cli_inspect.py::test_every_independent_case",
)


def pytest_collection_finish(session):
    """The objects every test keeps alive — the imported libraries (numba, polars, scipy, rerun),
    the collected tests — frozen out of the cycle collector: each full collection walked all of
    them again (measured: 9.6 -> 3.7 s of collections in the not-slow replay and decoder tests).
    Objects frozen are still freed by reference counting; only a cycle among them would stay."""
    import gc

    gc.collect()
    gc.freeze()


def pytest_collection_modifyitems(config, items):
    rank = {item.nodeid: next((i for i, p in enumerate(FIRST) if item.nodeid.startswith(p)), len(FIRST))
            for item in items}
    items.sort(key=lambda item: rank[item.nodeid])  # stable: the rest keep their order
