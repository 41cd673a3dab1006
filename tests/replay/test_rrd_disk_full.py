"""A full disk while an .rrd is written (issue #39.13): Rerun's file writer runs in a thread and may
stop without a word, its flush and its disconnect then waiting for ever - a batch's comparison.rrd
hung. ``rrd_file.flush_watched`` waits while the file grows and gives up when it does not."""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time

import pytest

from rigreplay.replay.errors import OutputError
from rigreplay.replay.rerun_out import rrd_file

from ..conftest import ROOT, SAMPLES


class _Writer:
    """A stream whose flush times out ``stalls`` times (the file growing ``grow`` bytes each time)
    before it returns, or raises ``fail``."""

    def __init__(self, path, *, stalls=10 ** 9, grow=0, fail=None):
        self.path, self.stalls, self.grow, self.fail, self.calls = path, stalls, grow, fail, 0

    def flush(self, *, timeout_sec):
        self.calls += 1
        if self.fail:
            raise RuntimeError(self.fail)
        if self.calls > self.stalls:
            return
        with open(self.path, "ab") as f:
            f.write(b"x" * self.grow)
        time.sleep(timeout_sec)
        raise RuntimeError("Flush timed out - not all log messages were sent")


def test_a_writer_that_stopped_is_an_error_not_a_hang(tmp_path, monkeypatch):
    monkeypatch.setattr(rrd_file, "_STUCK", [])  # (kept out of the module's list: this one is a fake)
    f = tmp_path / "x.rrd"
    f.write_bytes(b"")
    t0 = time.monotonic()
    with pytest.raises(OutputError, match="has not written for 0.2 s"):
        rrd_file.flush_watched(_Writer(f), f, "out/x.rrd", step_s=0.02, stall_s=0.2)
    assert time.monotonic() - t0 < 2


def test_a_slow_writer_is_waited_for_while_the_file_grows(tmp_path):
    f = tmp_path / "x.rrd"
    f.write_bytes(b"")
    w = _Writer(f, stalls=30, grow=10)  # 30 timeouts of 0.02 s = 0.6 s, longer than stall_s, growing
    rrd_file.flush_watched(w, f, "out/x.rrd", step_s=0.02, stall_s=0.2)
    assert w.calls == 31


def test_a_writer_that_says_it_stopped_is_an_error_at_once(tmp_path):
    f = tmp_path / "x.rrd"
    f.write_bytes(b"")
    with pytest.raises(OutputError, match="File-writer thread shut down prematurely"):
        rrd_file.flush_watched(_Writer(f, fail="File-writer thread shut down prematurely"), f, "x.rrd")


@pytest.mark.slow
def test_a_batch_onto_a_full_disk_ends_with_an_error(tmp_path):
    """The real thing: a 256 kB tmpfs, a batch of two sample logs (the tables fit, the comparison.rrd
    does not: about 150 kB are left for it, it takes more)."""
    logs = tmp_path / "logs"
    (logs / "tires").mkdir(parents=True)
    for name in ("tire2_v10.blf", "tire1_v10.log"):
        for suffix in ("", ".manifest.json"):
            shutil.copy(SAMPLES / f"{name}{suffix}", logs / f"{name}{suffix}")
    for f in ("rig.dbc", "rig.toml", "tires/tire1.toml", "tires/tire2.toml"):
        shutil.copy(SAMPLES / f, logs / f)
    small = tmp_path / "small"
    small.mkdir()
    if os.geteuid() != 0 or not shutil.which("mount") or subprocess.run(
            ["mount", "-t", "tmpfs", "-o", "size=256k", "tmpfs", str(small)], capture_output=True).returncode != 0:
        pytest.skip("cannot mount a small tmpfs here (needs root)")
    try:
        t0 = time.monotonic()
        r = subprocess.run([sys.executable, "-m", "rigreplay.replay.cli", "batch", str(logs), "-o", str(small / "out"),
                            "--workers", "1", "--no-progress"], capture_output=True, text=True, timeout=240, cwd=ROOT)
        assert r.returncode == 1 and "error: " in r.stderr and "the disk may be full" in r.stderr
        assert time.monotonic() - t0 < 120
        left = os.listdir(small / "out")
        assert "INCOMPLETE" in left and not [n for n in left if n.endswith(".rrd") or ".part" in n]
    finally:
        subprocess.run(["umount", str(small)], capture_output=True)
