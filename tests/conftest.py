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
    import warnings

    from rigreplay.decoders.recording import open_recording
    from rigreplay.replay.analysis.analyze import analyze, resolve_parameters

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rec = open_recording(SAMPLES / "tire2_v10.blf")
    tire, rig = resolve_parameters(rec, None, None)
    return analyze(rec, tire, rig)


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


# Tests that take seconds each (a real cluster, a browser, whole batches in worker processes,
# corpora): the `slow` tier. `pytest -m "not slow"` is the inner loop; `make test` runs all.
# One list rather than a mark in every file, so the tiering is seen (and changed) in one place.
SLOW = (
    "tests/replay/test_spans.py::test_the_spans",
    "tests/replay/test_spans.py::test_without",
    "tests/replay/test_spans.py::test_an_event",
    "tests/replay/test_dask_cluster.py::",
    "tests/web/",
    "tests/decoders/test_mcap_bomb.py::test_a_chunk_bomb",
    "tests/replay/test_batch.py::",
    "tests/replay/test_remote.py::test_batch",
    "tests/replay/test_report.py::test_batch",
    "tests/replay/test_report.py::test_report_command",
    "tests/replay/test_foreign_logs.py::",
    "tests/replay/test_cli_inspect.py::test_every_independent",
    "tests/replay/test_cli_inspect.py::test_the_independent",
    "tests/replay/test_cli_inspect.py::test_two_commands",
    "tests/test_faults.py::test_4_",
    "tests/test_faults.py::test_16_",
    "tests/test_faults.py::test_contract_batch",
    "tests/test_faults.py::test_15_a_missing_path_in_a_batch",
    "tests/decoders/test_bad_input.py::test_mutated_logs",
    "tests/replay/test_vstar_matrix.py::",
    "tests/replay/test_fit.py::",
    "tests/replay/test_view_connect.py::",
    "tests/replay/test_rerun_export.py::test_live_replay",
    "tests/test_architecture.py::test_the_built_wheel",
    "tests/test_startup.py::",
    "tests/replay/test_checks.py::test_strict",
    "tests/replay/test_checks.py::test_a_ring_sampled",
    "tests/replay/test_checks.py::test_a_ring_sensor_lagging",
    "tests/replay/test_lock_state.py::test_model_alongside",
    "tests/replay/test_analysis.py::test_rigid",
    "tests/replay/test_simulator.py::test_truth_sidecar",
    "tests/replay/test_cli_bifurcation.py::test_png_and_rrd",
    "tests/replay/test_rerun_export.py::test_interrupted_export",
    "tests/replay/test_rerun_export.py::test_a_gap",
    "tests/test_faults.py::test_8_a_cut_mf4",
    "tests/test_faults.py::test_1_export",
    "tests/replay/test_analysis.py::test_two_events_and_no_event",
    "tests/replay/test_logs.py::test_the_flags_win",
    "tests/test_faults.py::test_r2_bench_faults",
    "tests/test_faults.py::test_r2_2_",
    "tests/test_http.py::test_10_",
    "tests/test_http.py::test_3_",
    "tests/test_faults.py::test_r2_7_",
    "tests/test_faults.py::test_r2_5_writing_to_a_full_filesystem",
    "tests/test_faults.py::test_8_mf4_layout",
    "tests/test_faults.py::test_r2_13_",
    "tests/replay/test_rerun_export.py::test_documented_entities",
    "tests/replay/test_live.py::",  # buses, threads, worker processes: seconds each
    "tests/replay/test_serve_web.py::test_a_stop_signal",
    "tests/replay/test_rerun_export.py::test_ring_speed_equals_cantools",
    "tests/test_startup_imports.py::",  # fresh processes, each importing the libraries it checks
    "tests/test_http.py::test_11_",
    "tests/replay/test_span_groups.py::",  # simulated logs read whole and in groups
    "tests/decoders/test_mf4_blocks.py::test_a_cut_file",  # each cut file read by a child process
    "tests/decoders/test_mf4_fallback_isolated.py::test_a_batch",
    "tests/decoders/test_mf4_arrays.py::test_a_file_asammdf_cannot_open",
    "tests/replay/test_rerun_export.py::test_drum_speed_in_si",
    "tests/bench_support/test_indep_sim.py::test_a_log_decodes_back",
)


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
    "tests/replay/test_rrd_disk_full.py::test_a_batch_onto",  # 20 s of it a wait: beside the others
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
    for item in items:
        if item.nodeid.startswith(SLOW):
            item.add_marker(pytest.mark.slow)
    rank = {item.nodeid: next((i for i, p in enumerate(FIRST) if item.nodeid.startswith(p)), len(FIRST))
            for item in items}
    items.sort(key=lambda item: rank[item.nodeid])  # stable: the rest keep their order
