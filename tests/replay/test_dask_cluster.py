"""``batch --scheduler`` on a real cluster: a ``dask scheduler`` and two ``dask worker``
processes on 127.0.0.1 (the programs distributed installs), started from a folder of their own.
The table equals the local run's; a worker killed mid-batch loses no log (its tasks are
retried on the other); every output — the table, the per-log .rrd files — is written by the
client, never by a worker (workers return the .rrd bytes); paths typed relative to the user's
folder work on workers that run elsewhere."""
from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from rigreplay.replay.batch import BatchOptions, run_batch

from ..conftest import SAMPLES

pytestmark = pytest.mark.slow  # (seconds each: the `slow` tier)

LOGS = ("tire2_v10.blf", "tire1_v10.log", "tire_stiff_v10.blf")


COPIES = 2  # each log twice (a/ and b/): a batch long enough to kill a worker in the middle of


@pytest.fixture()
def folder(tmp_path):
    d = tmp_path / "logs"
    (d / "tires").mkdir(parents=True)
    for copy in "ab"[:COPIES]:
        for name in LOGS:
            for suffix in ("", ".manifest.json"):
                if (SAMPLES / f"{name}{suffix}").exists():
                    (d / copy).mkdir(exist_ok=True)
                    text = (SAMPLES / f"{name}{suffix}").read_bytes()
                    if suffix:  # the manifest's files are one folder up from the copy
                        text = text.replace(b'"tires/', b'"../tires/').replace(b'"rig.', b'"../rig.')
                    (d / copy / f"{name}{suffix}").write_bytes(text)
    for f in ("rig.dbc", "rig.toml", *(f"tires/{p.name}" for p in (SAMPLES / "tires").glob("*.toml"))):
        shutil.copy(SAMPLES / f, d / f)
    return d


def _start(args, cwd, log):
    return subprocess.Popen(args, cwd=cwd, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)


def _stop(proc):
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)


def test_a_real_cluster_gives_the_local_table_and_survives_a_killed_worker(folder, tmp_path, monkeypatch):
    pytest.importorskip("distributed")
    dask = Path(sys.executable).with_name("dask")
    if not dask.exists():
        pytest.skip("no dask command beside this Python")
    monkeypatch.chdir(folder.parent)  # the user types the folder relative to here; the workers run elsewhere
    # the tables alone (the figures are the client's, drawn from the table: tests/replay/test_batch.py)
    run_batch([folder.name], tmp_path / "local", progress=False, tables_only=True)  # in this process
    workdir = tmp_path / "cluster"  # the scheduler's and workers' own folder: nothing may appear there
    workdir.mkdir()
    sched_file = workdir / "scheduler.json"
    out = (workdir / "processes.log").open("w")
    procs = [_start([str(dask), "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                     "--scheduler-file", str(sched_file)], workdir, out)]
    try:
        deadline = time.monotonic() + 60
        while not sched_file.exists() and time.monotonic() < deadline:
            time.sleep(0.2)
        assert sched_file.exists(), "the dask scheduler did not start"
        address = json.loads(sched_file.read_text())["address"]
        for _ in range(2):
            procs.append(_start([str(dask), "worker", address, "--nthreads", "1", "--nworkers", "1", "--no-dashboard",
                                 "--local-directory", str(workdir / "scratch")], workdir, out))
        from distributed import Client

        with Client(address, timeout=60) as client:
            client.wait_for_workers(2, timeout=120)
            first = procs[1]

            killed_while = {}

            def kill_one_worker_mid_batch():
                deadline = time.monotonic() + 120
                while not any(client.processing().values()) and time.monotonic() < deadline:
                    time.sleep(0.05)  # until tasks are running
                time.sleep(1.0)
                killed_while["tasks_left"] = sum(len(v) for v in client.processing().values())
                os.killpg(first.pid, signal.SIGKILL)

            killer = threading.Thread(target=kill_one_worker_mid_batch, daemon=True)
            killer.start()
            before = set(os.listdir(workdir))
            remote = run_batch([folder.name], tmp_path / "dask", opt=BatchOptions(rrd_dir=str(tmp_path / "dask" / "rrd")),
                               progress=False, scheduler=client, tables_only=True)
            killer.join(timeout=30)
        assert first.poll() is not None and killed_while.get("tasks_left", 0) > 0, \
            f"the worker was not killed during the batch ({killed_while})"
        assert remote.analyzed == COPIES * len(LOGS)  # no log lost to the dead worker
        assert all(not Path(r.file).is_absolute() for r in remote.rows)  # named as the user typed them
        assert (tmp_path / "dask" / "summary.csv").read_text() == (tmp_path / "local" / "summary.csv").read_text()
        import polars as pl

        statuses = pl.read_csv(tmp_path / "local" / "summary.csv")["status"].to_list()
        assert "error" not in statuses and "internal error" not in statuses, statuses  # a table worth comparing
        rrds = sorted(p.name for p in (tmp_path / "dask" / "rrd").glob("*.rrd"))
        assert len(rrds) == COPIES * len(LOGS)
        # the workers wrote nothing where they ran, nor beside the logs
        after = set(os.listdir(workdir)) - before - {"scratch"}
        assert not after, after
        assert not list(folder.rglob("*.rrd")) and not list(folder.rglob("summary.*"))
    finally:
        for p in reversed(procs):
            _stop(p)
        out.close()
