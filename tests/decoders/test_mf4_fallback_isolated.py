"""An MF4 the direct block reader declines is read by asammdf (its arrays, else python-can's
MF4Reader) in a child process (decoders/mf4_fallback.py): asammdf segfaults on some damaged
files, and that is one ``error:`` line of the CLI, one error row of a batch, never the end of
the process. A file the direct reader takes starts no child.

The crash is made here, not borrowed from a third party's bug: ``crashing_child`` replaces the
child's code with one that kills itself with SIGSEGV, so the tests hold whatever asammdf a machine
has. One test (``test_the_real_asammdf_crash``) tracks asammdf's own behaviour on the crafted file
and skips, saying so, where that asammdf reads it."""
from __future__ import annotations

import shutil
import struct
import subprocess
import time

import polars as pl
import pytest

can = pytest.importorskip("can")
pytest.importorskip("asammdf")

from rigreplay.decoders.can_frames import _read_with_python_can, frames_table  # noqa: E402
from rigreplay.decoders.errors import CorruptLogError  # noqa: E402
from rigreplay.decoders.fast_can import mf4  # noqa: E402
from rigreplay.decoders.fast_can.mf4_blocks import read_direct  # noqa: E402

from ..conftest import SAMPLES  # noqa: E402


def _write(path, n=30):
    """python-can's MF4Writer's log of ``n`` data frames (it adds empty error and remote frame groups)."""
    with can.MF4Writer(str(path), compression_level=0) as w:
        for i in range(n):
            w.on_message_received(can.Message(timestamp=1_700_000_000 + i * 1e-3, arbitration_id=0x100 + i % 7,
                                              data=bytes([i % 256] * 8), channel=1))
    return path


def _channel_block(raw: bytes, name: str) -> int:
    """Where the ##CN block of the channel named ``name`` starts."""
    at = raw.find(b"##CN")
    while at >= 0:
        links = struct.unpack_from(f"<{struct.unpack_from('<Q', raw, at + 16)[0]}Q", raw, at + 24)
        tx = links[2]  # cn_tx_name
        if raw[tx + 24:tx + struct.unpack_from("<Q", raw, tx + 8)[0]].split(b"\0")[0] == name.encode():
            return at
        at = raw.find(b"##CN", at + 1)
    raise AssertionError(f"no channel {name}")


def _segfaulting(path):
    """A log the direct reader declines, on which asammdf 8.8.28 segfaulted. Found by mutating python-can-written logs
    and reading each in a child: seed 2124 of that search set byte 4302 of this 10520-byte file
    to 160 — the third byte of the ``CAN_DataFrame.IDE`` channel's byte offset in the record, 13,
    which becomes 0xA0000D, 10 MB past the 84-byte record. The direct reader declines the file
    (a field outside the record); asammdf reads where the offset says."""
    raw = bytearray(_write(path).read_bytes())
    at = _channel_block(raw, "CAN_DataFrame.IDE")
    data = at + 24 + 8 * struct.unpack_from("<Q", raw, at + 16)[0]  # the block's data after its links
    assert struct.unpack_from("<I", raw, data + 4)[0] == 13  # cn_byte_offset
    raw[data + 6] = 0xA0
    path.write_bytes(bytes(raw))
    assert read_direct(path) is None
    return path


@pytest.fixture
def crashing_child(monkeypatch):
    """The fallback's child dies of SIGSEGV as asammdf did on a damaged file (a real signal, raised
    by the child on itself: the parent sees exactly what a crash in asammdf shows it)."""
    monkeypatch.setattr(mf4, "CHILD_CODE", "import os, signal; os.kill(os.getpid(), signal.SIGSEGV)")


def test_the_real_asammdf_crash(tmp_path):
    """Tracks an upstream behaviour: asammdf 8.8.28 segfaulted on the crafted file; later releases
    read it. Where the installed asammdf does not crash, this skips with the version."""
    import asammdf

    path = _segfaulting(tmp_path / "crash.mf4")
    try:
        mf4.read_mf4(path)
    except CorruptLogError as exc:
        if "crashed" not in str(exc):
            pytest.skip(f"asammdf {asammdf.__version__} does not crash on the crafted file: {exc}")
        assert "signal 11, SIGSEGV" in str(exc) and exc.source == str(path)
    else:
        pytest.skip(f"asammdf {asammdf.__version__} reads the crafted file without crashing")


def test_asammdf_crashing_is_a_corrupt_log_error_naming_the_signal(tmp_path, crashing_child):
    path = _segfaulting(tmp_path / "crash.mf4")
    with pytest.raises(CorruptLogError, match=r"asammdf crashed reading it \(signal 11, SIGSEGV\)") as exc:
        mf4.read_mf4(path)
    assert exc.value.source == str(path)


def test_the_cli_says_one_error_line(tmp_path, capsys, crashing_child):
    """In this process: had asammdf run here, its crash would have ended the test run."""
    from rigreplay.replay.cli import main

    path = _segfaulting(tmp_path / "crash.mf4")
    assert main(["decode", str(path), "--dbc", str(SAMPLES / "rig.dbc"), "-o", str(tmp_path / "out.csv")]) != 0
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"error: {path}: asammdf crashed reading it (signal 11"), err
    assert not (tmp_path / "out.csv").exists()


@pytest.mark.slow
def test_a_batch_records_it_and_analyzes_the_good_log(tmp_path, monkeypatch, crashing_child):
    from rigreplay.replay import batch_outputs
    from rigreplay.replay.batch import run_batch

    monkeypatch.setattr(batch_outputs, "_draw_outputs", lambda *a: None)  # the figures: not what is tested here
    d = tmp_path / "logs"
    (d / "tires").mkdir(parents=True)
    for f in ("tire1_v10.log", "tire1_v10.log.manifest.json", "rig.dbc", "rig.toml", "tires/tire1.toml"):
        shutil.copy(SAMPLES / f, d / f)
    _segfaulting(d / "crash.mf4")
    shutil.copy(SAMPLES / "tire1_v10.log.manifest.json", d / "crash.mf4.manifest.json")
    got = run_batch([str(d)], tmp_path / "out", progress=False, tables_only=True)
    frame = pl.read_parquet(tmp_path / "out" / "summary.parquet")
    assert frame["file"].str.split("/").list.last().sort().to_list() == ["crash.mf4", "tire1_v10.log"]
    row = frame.filter(pl.col("file").str.ends_with("crash.mf4")).row(0, named=True)
    assert row["status"] == "error" and "asammdf crashed reading it (signal 11" in row["error"]
    good = frame.filter(pl.col("file").str.ends_with("tire1_v10.log")).row(0, named=True)
    assert good["status"] in ("stable_above_floor", "not_observable") and got.analyzed == 2  # the sample's answer (tests/replay/test_batch.py)


def test_a_file_the_direct_reader_takes_starts_no_child(tmp_path, monkeypatch):
    path = _write(tmp_path / "good.mf4")
    monkeypatch.setattr(subprocess, "run", lambda *a, **k: pytest.fail("a child started"))
    assert mf4.read_mf4(path).t_s.size == 30


def test_asammdf_in_the_child_gives_python_cans_frames(tmp_path):
    """The route of a file the direct reader declines, on a file it would take: python-can's frames."""
    path = _write(tmp_path / "w.mf4", n=12)
    got = frames_table(mf4.read_with_asammdf(path))
    want = _read_with_python_can(path)
    assert got.height == want.height == 12
    for c in want.columns:
        assert got[c].to_list() == want[c].to_list(), c


def test_a_reader_that_never_finishes_is_stopped_and_said(tmp_path, monkeypatch):
    """A child past its time limit (a reader sent round a loop: here one that sleeps) is killed and
    the file is a CorruptLogError saying so, not a hang."""
    bad = tmp_path / "x.mf4"
    bad.write_bytes(b"MDF     4.10    " + bytes(100))
    monkeypatch.setattr(mf4, "CHILD_CODE", "import time; time.sleep(60)")
    monkeypatch.setattr(mf4, "CHILD_BASE_S", 0.5)
    t0 = time.monotonic()
    with pytest.raises(CorruptLogError, match=r"did not finish reading it in \d+ s \(stopped\)"):
        mf4.read_with_asammdf(bad)
    assert time.monotonic() - t0 < 10
