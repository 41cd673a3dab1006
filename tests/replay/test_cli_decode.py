"""``rigreplay decode``: tables a user can open, errors as one line, nothing half-written."""
from __future__ import annotations

import can
import numpy as np
import polars as pl
import pytest

from rigreplay.replay.cli import main

from ..conftest import SAMPLES


def test_decode_to_parquet_reads_back_in_si(tmp_path, capsys):
    out = tmp_path / "t2.parquet"
    assert main(["decode", str(SAMPLES / "tire2_v10.blf"), "-o", str(out)]) == 0
    frame = pl.read_parquet(out)
    assert {"t_s", "dyno_speed_mps", "wheel_speed_radps", "ring_speed_radps", "normal_load_n"} <= set(frame.columns)
    assert frame["dyno_speed_mps"].max() == pytest.approx(10.0, abs=0.1)
    assert "wrote" in capsys.readouterr().out


def test_decode_frames_to_csv_matches_python_can(tmp_path):
    out = tmp_path / "frames.csv"
    assert main(["decode", str(SAMPLES / "tire1_v10.asc"), "--table", "frames", "-o", str(out)]) == 0
    frame = pl.read_csv(out)
    ref = list(can.LogReader(str(SAMPLES / "tire1_v10.asc")))
    assert frame.height == len(ref)
    assert frame["payload"][7] == bytes(ref[7].data).hex()
    np.testing.assert_allclose(frame["t_s"].to_numpy(), [m.timestamp for m in ref])


@pytest.mark.parametrize("args, match", [
    (["decode", "nope.blf", "-o", "x.parquet"], "nope.blf: No such file"),
    (["decode", str(SAMPLES / "rig.toml"), "-o", "x.parquet"], "no reader for .toml"),
    (["decode", str(SAMPLES / "tire2_v10.blf"), "-o", "x.xlsx"], "cannot write .xlsx"),
])
def test_errors_are_one_line(tmp_path, capsys, args, match):
    args = [a if not a.startswith("x.") else str(tmp_path / a) for a in args]
    assert main(args) == 1
    err = capsys.readouterr().err
    assert err.startswith("error: ") and match in err and "Traceback" not in err


def test_failed_decode_leaves_no_output(tmp_path, capsys):
    bad = tmp_path / "bad.blf"
    bad.write_bytes(b"LOGG" + bytes(200))
    out = tmp_path / "out.parquet"
    assert main(["decode", str(bad), "--dbc", str(SAMPLES / "rig.dbc"), "-o", str(out)]) == 1
    assert not out.exists() and list(tmp_path.iterdir()) == [bad]
    assert capsys.readouterr().err.startswith(f"error: {bad}")
