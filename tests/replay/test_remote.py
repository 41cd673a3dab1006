"""Logs named by URL (fsspec): fetched once with their manifest and the files it names; the
batch table shows the URL; ``file://`` is used in place. fsspec's in-memory filesystem stands
in for an object store (``s3://`` works the same with s3fs installed)."""
from __future__ import annotations

import json

import polars as pl
import pytest

from rigreplay.replay.cli import main

from ..conftest import SAMPLES

fsspec = pytest.importorskip("fsspec")


@pytest.fixture()
def store():
    fs = fsspec.filesystem("memory")
    root = "/rigstore"
    for name in ("tire2_v10.blf", "tire2_v10.blf.manifest.json", "tire_stiff_v10.blf",
                 "tire_stiff_v10.blf.manifest.json", "rig.dbc", "rig.toml", "tires/tire2.toml", "tires/tire_stiff.toml"):
        fs.pipe(f"{root}/{name}", (SAMPLES / name).read_bytes())
    yield "memory://rigstore"
    fs.rm(root, recursive=True)


def test_analyze_a_log_by_url_with_its_manifest(store, tmp_path, capsys, monkeypatch):
    monkeypatch.setattr("rigreplay.replay.remote.DEFAULT_CACHE", tmp_path / "cache")
    assert main(["analyze", f"{store}/tire2_v10.blf", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    truth = json.loads((SAMPLES / "tire2_v10.blf.truth.json").read_text())
    assert out["tire"] == "tire2" and out["events"][0]["v_star_model_mps"] == pytest.approx(truth["v_star_mps"], abs=0.1)
    # (the folder's own mark, remote.REMOTE_MARK, aside)
    fetched = sorted(p.name for p in (tmp_path / "cache").rglob("*") if p.is_file() and p.name != ".fetched-from")
    assert fetched == ["rig.dbc", "rig.toml", "tire2.toml", "tire2_v10.blf", "tire2_v10.blf.manifest.json"]


@pytest.mark.slow
def test_batch_over_a_url_folder_names_rows_by_url(store, tmp_path):
    out = tmp_path / "out"
    assert main(["batch", store, "-o", str(out), "--workers", "1", "--no-progress", "--tables-only"]) == 0
    files = sorted(pl.read_csv(out / "summary.csv")["file"].to_list())
    assert files == [f"{store}/tire2_v10.blf", f"{store}/tire_stiff_v10.blf"]
    local = main(["batch", str(SAMPLES / "tire2_v10.blf"), "-o", str(tmp_path / "loc"), "--workers", "1",
                  "--no-progress", "--tables-only"])
    assert local == 0
    a = pl.read_csv(out / "summary.csv").filter(pl.col("tire") == "tire2").drop("file", "tire_file", "rig_file")
    b = pl.read_csv(tmp_path / "loc" / "summary.csv").drop("file", "tire_file", "rig_file")
    assert a.equals(b)  # the same analysis as from the local file


def test_file_urls_are_read_in_place_and_a_missing_url_is_a_clear_error(tmp_path, capsys):
    assert main(["decode", f"file://{SAMPLES / 'tire2_v10.blf'}", "-o", str(tmp_path / "x.parquet")]) == 0
    assert main(["decode", "memory://nowhere/x.blf", "-o", str(tmp_path / "y.parquet")]) == 1
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "memory://nowhere/x.blf" in err and "cannot be fetched" in err
