"""``rigreplay batch``: the sample logs give the paper's answer, bad logs are rows, re-runs
skip what is up to date (a Dask cluster: tests/replay/test_dask_cluster.py)."""
from __future__ import annotations

import json
import shutil

import polars as pl
import pytest

from rigreplay.replay.batch import BatchOptions, run_batch
from rigreplay.replay.cli import main

from ..conftest import SAMPLES
from .rrd_read import Rrd, rrd_verify

pytestmark = pytest.mark.slow  # (seconds each: the `slow` tier)


@pytest.fixture()
def logs(tmp_path):
    """A small rig folder: tire 2 and tire 1 tests, their sidecars and parameter files, one corrupt log."""
    d = tmp_path / "logs"
    (d / "tires").mkdir(parents=True)
    for name in ("tire2_v10.blf", "tire1_v10.log"):
        for suffix in ("", ".manifest.json", ".truth.json"):
            shutil.copy(SAMPLES / f"{name}{suffix}", d / f"{name}{suffix}")
    for f in ("rig.dbc", "rig.toml", "tires/tire1.toml", "tires/tire2.toml"):
        shutil.copy(SAMPLES / f, d / f)
    (d / "sub").mkdir()
    (d / "sub" / "broken.blf").write_bytes(b"LOGG" + bytes(300))
    return d


def test_batch_finds_tire2_unstable_and_tire1_stable(logs, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["batch", str(logs), "-o", str(out), "--workers", "1", "--no-progress", "--tables-only"]) == 2  # broken.blf unreadable
    frame = pl.read_parquet(out / "summary.parquet")
    assert sorted(frame["file"].str.split("/").list.last().to_list()) == ["broken.blf", "tire1_v10.log", "tire2_v10.blf"]
    t2 = frame.filter(pl.col("tire") == "tire2").row(0, named=True)
    t1 = frame.filter(pl.col("tire") == "tire1").row(0, named=True)
    assert t2["status"] == "measured" and 4.0 <= t2["v_star_measured_mps"] <= 5.2  # the paper: about 4 m/s
    assert t2["v_star_measured_ci_low_mps"] < t2["v_star_measured_mps"] < t2["v_star_measured_ci_high_mps"]
    assert t1["status"] in ("stable_above_floor", "not_observable") and t1["v_star_measured_mps"] is None and t1["v_star_model_mps"] < 1.0
    bad = frame.filter(pl.col("file").str.ends_with("broken.blf")).row(0, named=True)
    assert bad["status"] == "error" and "broken.blf" in bad["error"]
    # the model column is what `rigreplay bifurcation` says at the event's load
    capsys.readouterr()
    assert main(["bifurcation", "--tire", str(SAMPLES / "tires/tire2.toml"), "--rig", str(SAMPLES / "rig.toml"),
                 "--load-n", str(t2["normal_load_n"]), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["v_star_mps"] == pytest.approx(t2["v_star_model_mps"], abs=1e-6)
    assert pl.read_csv(out / "summary.csv").height == frame.height
    report = (out / "report.md").read_text()
    assert f"| tire2 | 1 | {t2['v_star_measured_mps']:.2f} (" in report and "- tire2: 1 v* measured" in report and "broken.blf" in report


def test_rerun_skips_up_to_date_logs_and_outputs_are_deterministic(logs, tmp_path):
    out = tmp_path / "out"
    first = run_batch([str(logs)], out, progress=False)
    csv1 = (out / "summary.csv").read_bytes()
    drawn = {p.name: p.stat().st_mtime_ns for p in out.glob("*.*") if p.suffix in (".html", ".rrd", ".md")}
    again = run_batch([str(logs)], out, progress=False)
    # the two good logs come from the cache; the broken one is tried again (errors are not cached)
    assert (first.analyzed, again.analyzed, again.skipped) == (3, 1, 2)
    assert (out / "summary.csv").read_bytes() == csv1
    # the same table: the figures, comparison.rrd and the pages are not drawn again
    assert {n: (out / n).stat().st_mtime_ns for n in drawn} == drawn
    (logs / "tires/tire1.toml").write_text((logs / "tires/tire1.toml").read_text().replace("1.1", "1.2", 1))
    changed = run_batch([str(logs)], out, progress=False)
    assert (changed.analyzed, changed.skipped) == (2, 1)  # tire 1's log (and the broken one) redone, tire 2's not
    assert (out / "report.html").stat().st_mtime_ns != drawn["report.html"]  # a new table: drawn again
    for entry in (out / "cache").glob("*.json"):  # a broken cache entry is a miss, not the end of the batch
        entry.write_text("{not json")
    assert run_batch([str(logs)], out, progress=False).analyzed == 3
    assert run_batch([str(logs)], out, progress=False, force=True).analyzed == 3


@pytest.fixture(scope="module")
def tire2_batch(tmp_path_factory):
    """One batch of tire2_v10.blf, shared by the tests that only read its outputs."""
    return run_batch([str(SAMPLES / "tire2_v10.blf")], tmp_path_factory.mktemp("tire2_batch") / "out", progress=False)


def test_comparison_rrd_has_figure4_with_the_data(tire2_batch):
    import numpy as np

    from rigreplay.replay.rerun_out.plot2d import PX_PER_DECADE, PX_PER_MPS_V

    res = tire2_batch
    assert rrd_verify(res.outputs["rrd"]).returncode == 0
    rrd = Rrd(res.outputs["rrd"])
    try:
        t = rrd.dataset.reader(index=None).to_arrow_table()

        def xy(col):  # the 2-D geometry back in K_T [N m/rad] and v* [m/s]
            a = np.array(col, float).reshape(-1, 2)
            return 10 ** (a[:, 0] / PX_PER_DECADE), -a[:, 1] / PX_PER_MPS_V

        (strip,) = t.column("/figure4_plot/tire2/model:LineStrips2D:strips").to_pylist()[0][:1]
        kt, v_model = xy(strip)
        kt_m, v_meas = xy(t.column("/figure4_plot/tire2/measured:Points2D:positions").to_pylist()[0])
        row = res.rows[0]
        assert v_meas[0] == pytest.approx(row.v_star_measured_mps, rel=1e-5)
        assert kt_m[0] == pytest.approx(row.kt_effective_nm_per_rad, rel=1e-5)
        # the linear-K_T curve at the tire's effective stiffness passes near the measured point
        assert float(np.interp(kt_m[0], kt, v_model)) == pytest.approx(row.v_star_model_mps, abs=0.3)
        cols = set(t.column_names)  # the Figure 5 plane as the report's image
        assert "/figure5/tire2:EncodedImage:blob" in cols
        # v* per test drawn natively: the measured dot at v*, its bar from the interval's ends
        from rigreplay.replay.rerun_out.overlay import ROW_PX_PER_MPS

        (dot,) = np.array(t.column("/v_star_per_test/measured:Points2D:positions").to_pylist()[0], float)
        assert dot[0] / ROW_PX_PER_MPS == pytest.approx(row.v_star_measured_mps, rel=1e-5)
        bar = np.array(t.column("/v_star_per_test/measured_interval:LineStrips2D:strips").to_pylist()[0][0], float)
        assert sorted(bar[:, 0] / ROW_PX_PER_MPS) == pytest.approx(
            [row.v_star_measured_ci_low_mps, row.v_star_measured_ci_high_mps], rel=1e-5)
    finally:
        rrd.close()


def test_comparison_overlays_the_ring_speed_from_the_hub_at_rest(tire2_batch):
    """The overlay's samples are the log's own ring speed, shifted by the event's hub-at-rest time
    (read here from the analysis of the log itself), and sigma over drum speed is the windows' sigma."""
    import numpy as np

    from rigreplay.replay.logs import LogOptions, analyze_log
    from rigreplay.replay.rerun_out.overlay import TIMELINE_FROM_REST

    analysis = analyze_log(SAMPLES / "tire2_v10.blf", LogOptions())
    (ea,) = analysis.events
    frame = analysis.recording.frame
    rrd = Rrd(tire2_batch.outputs["rrd"])
    try:
        t, ring = rrd.series("/overlay/ring_speed_radps/test_0", index=TIMELINE_FROM_REST)
        ts, sigma = rrd.series("/overlay/sigma_per_s/test_0", index=TIMELINE_FROM_REST)
    finally:
        rrd.close()
    assert 0.0 <= t[0] < 0.5 and t.size > 500  # from the settled hub at rest on
    t_log, ring_log = frame["t_s"].to_numpy(), frame["ring_speed_radps"].to_numpy()
    target = t + ea.event.t_rest_s
    at = np.clip(np.searchsorted(t_log, target), 1, t_log.size - 1)
    at = np.where(np.abs(t_log[at - 1] - target) < np.abs(t_log[at] - target), at - 1, at)  # the nearest sample
    assert np.allclose(t_log[at], target, atol=2e-6)  # (the cache keeps 1 us)
    assert np.allclose(ring_log[at], ring, rtol=1e-5, atol=1e-5)
    g = ea.growth
    assert np.allclose(ts, g.t_s - ea.event.t_rest_s, atol=1e-6) and np.allclose(sigma, g.sigma_per_s, atol=1e-5)


def test_per_log_rrd_when_asked_unique_across_folders(logs, tmp_path):
    (logs / "again").mkdir()
    for suffix in ("", ".manifest.json"):
        shutil.copy(logs / f"tire2_v10.blf{suffix}", logs / "again" / f"tire2_v10.blf{suffix}")
    (logs / "again" / "tire2_v10.blf.manifest.json").write_text(
        (logs / "tire2_v10.blf.manifest.json").read_text().replace('"tires/', '"../tires/').replace('"rig.', '"../rig.'))
    out = tmp_path / "out"
    run_batch([str(logs / "tire2_v10.blf"), str(logs / "again" / "tire2_v10.blf")], out,
              opt=BatchOptions(rrd_dir=str(out / "rrd")), progress=False, tables_only=True)
    assert sorted(p.name for p in (out / "rrd").iterdir()) == ["again_tire2_v10_blf.rrd", "tire2_v10_blf.rrd"]
    assert rrd_verify(out / "rrd" / "again_tire2_v10_blf.rrd").returncode == 0


def test_batch_over_the_sample_logs_folder(tmp_path):
    res = run_batch([str(SAMPLES)], tmp_path / "out", progress=False, tables_only=True)
    frame = pl.read_parquet(res.outputs["parquet"])
    t2 = frame.filter((pl.col("tire") == "tire2") & (pl.col("status") == "measured"))
    t1 = frame.filter((pl.col("tire") == "tire1") & pl.col("event").is_not_null())
    assert t2.height >= 5 and t2["v_star_measured_mps"].is_between(4.0, 5.2).all()
    assert t1.height == 2 and t1["v_star_measured_mps"].is_null().all() and (t1["v_star_model_mps"] < 1.0).all()
    assert frame.filter(pl.col("file").str.ends_with("tire1_coastdown.log"))["status"].to_list() == ["no event"]


def test_outputs_inside_the_input_folder_are_not_read_back_as_logs(logs):
    first = run_batch([str(logs)], logs / "out", progress=False, tables_only=True)
    assert (logs / "out" / "summary.csv").exists()
    again = run_batch([str(logs)], logs / "out", progress=False, force=True, tables_only=True)
    assert [r.file for r in again.rows] == [r.file for r in first.rows]


def test_comparison_draws_figure4_without_a_timeline(tire2_batch):
    """The 2-D Figure 4: a measured point per event with v*, at its effective K_T (log axis) and v*."""
    import numpy as np

    from rigreplay.replay.rerun_out.plot2d import PX_PER_DECADE, PX_PER_MPS_V

    res = tire2_batch
    row = pl.read_parquet(res.outputs["parquet"]).row(0, named=True)
    rrd = Rrd(res.outputs["rrd"])
    try:
        xy = np.asarray(rrd.static()["/figure4_plot/tire2/measured:Points2D:positions"], float).reshape(-1, 2)
    finally:
        rrd.close()
    assert xy[0, 0] == pytest.approx(np.log10(row["kt_effective_nm_per_rad"]) * PX_PER_DECADE, rel=1e-6)
    assert -xy[0, 1] / PX_PER_MPS_V == pytest.approx(row["v_star_measured_mps"], rel=1e-6)


def test_tables_only_writes_the_tables_and_keeps_no_figures_of_another_table(logs, tmp_path, capsys):
    """``--tables-only``: summary.parquet, .csv and report.md as a whole run writes them, no figures;
    the drawn outputs of an earlier run stay while they show the same table, and go once it changed."""
    out, drawn = tmp_path / "out", ("report.html", "comparison.rrd", ".outputs.sha256")
    log = str(logs / "tire2_v10.blf")
    assert main(["batch", log, "-o", str(out), "--no-progress", "--tables-only"]) == 0
    assert "report.html" not in capsys.readouterr().out  # what it says it wrote
    assert sorted(p.name for p in out.iterdir() if p.is_file()) == ["report.md", "summary.csv", "summary.parquet"]
    tables = {n: (out / n).read_bytes() for n in ("summary.csv", "report.md")}
    whole = run_batch([log], out, progress=False, force=True)  # the same log, every output
    assert {n: (out / n).read_bytes() for n in tables} == tables and all((out / n).is_file() for n in drawn)
    kept = run_batch([log], out, progress=False, force=True, tables_only=True)  # the same table: the figures show it
    assert set(kept.outputs) == set(whole.outputs) and all((out / n).is_file() for n in drawn)
    run_batch([log, str(logs / "tire1_v10.log")], out, progress=False, tables_only=True)  # another table
    assert not any((out / n).exists() for n in drawn)
    assert pl.read_csv(out / "summary.csv").height == 2


def test_v_star_per_test_points_a_bound_towards_where_v_star_is(tmp_path):
    """A row whose v* is above the test's speeds gets an arrow to the right of its bound, one below
    them an arrow to the left (the rows' status, read as the table's own column)."""
    import numpy as np
    import rerun as rr

    from rigreplay.replay.batch_table import Row, summary_frame
    from rigreplay.replay.rerun_out.overlay import ROW_PX_PER_MPS, send_v_star_per_test

    frame = summary_frame([Row(file="a.blf", tire="t", event=0, status="above", v_star_measured_bound_mps=6.0),
                           Row(file="b.blf", tire="t", event=0, status="below", v_star_measured_bound_mps=3.0)])
    stream = rr.RecordingStream("rigreplay_test")
    path = tmp_path / "v.rrd"
    stream.save(str(path))
    send_v_star_per_test(stream, "/v", frame, {})
    stream.flush()
    stream.disconnect()
    rrd = Rrd(path)
    try:
        static = rrd.static()
        origins = np.asarray(static["/v/bound:Arrows2D:origins"], float).reshape(-1, 2)
        vectors = np.asarray(static["/v/bound:Arrows2D:vectors"], float).reshape(-1, 2)
    finally:
        rrd.close()
    assert origins[:, 0] / ROW_PX_PER_MPS == pytest.approx([6.0, 3.0])
    assert vectors[0, 0] > 0 > vectors[1, 0]  # above: towards higher speeds; below: towards lower
