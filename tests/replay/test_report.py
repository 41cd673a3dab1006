"""``rigreplay report`` and the figures behind it: checked by content (the data behind each
figure equal the analysis), the HTML references every figure, images decode at their size."""
from __future__ import annotations

import base64
import io
import re

import numpy as np
import pytest
from PIL import Image

from rigreplay.replay.cli import main

from ..conftest import SAMPLES


@pytest.fixture(scope="module")
def analysis(tire2_analysis):
    return tire2_analysis


def _line(fig, label):
    ax = fig.axes[0]
    (line,) = [ln for ln in ax.lines if ln.get_label() == label]
    return line.get_xydata()


def test_event_figures_draw_the_analysis_data(analysis):
    from rigreplay.replay.analysis.picture import sigma_of_speed
    from rigreplay.replay.report import figures as F

    ea = analysis.events[0]
    fig = F.ring_figure(ea, analysis.recording.frame, title="x")
    xy = _line(fig, "model")
    np.testing.assert_array_equal(xy[:, 1], ea.model.ring_speed_radps)
    np.testing.assert_allclose(xy[:, 0], ea.model.t_s - ea.event.t_lock_s)
    meas = _line(fig, "measured")
    ring = analysis.recording.frame["ring_speed_radps"].to_numpy()[ea.event.i_lock:ea.event.i_end]
    np.testing.assert_array_equal(meas[:, 1], ring)
    pic = sigma_of_speed(ea)
    fig = F.sigma_v_figure(pic, title="x")
    np.testing.assert_array_equal(_line(fig, "σ model")[:, 1], pic.sigma_model_per_s)
    np.testing.assert_array_equal(_line(fig, "σ measured")[:, 1], pic.sigma_fit_per_s)
    marker = _line(fig, f"v* model {pic.v_star_model_mps:.2f} m/s")
    assert marker[0, 0] == pic.v_star_model_mps and marker[0, 1] > 0.0  # a pin's head above sigma = 0
    meas = [c for c in fig.axes[0].containers if str(c.get_label()).startswith("v* measured")][0]
    assert meas.lines[0].get_xydata()[0, 1] < 0.0  # and the measured one's below: 0.03 m/s apart, never on each other
    assert fig.axes[0].get_xlabel() == "drum speed [m/s]" and "[1/s]" in fig.axes[0].get_ylabel()
    fig = F.sigma_t_figure(ea, title="x")
    np.testing.assert_array_equal(_line(fig, "measured")[:, 1], ea.growth.sigma_per_s)
    fig = F.drum_ring_figure(ea, analysis.recording.frame, title="x")
    (drum,) = [ln for ln in fig.axes[0].lines if ln.get_label() == "drum speed"]
    (ring,) = [ln for ln in fig.axes[1].lines if ln.get_label() == "ring speed"]
    assert drum.get_xdata()[0] < ea.event.t_brake_s < ea.event.t_stop_s < ring.get_xdata()[-1]
    assert {ln.get_label() for ln in fig.axes[0].lines} >= {"brake", "lock", "drum stop"}  # the instants marked


def test_figures_are_reproducible_and_of_the_fixed_size(analysis):
    from rigreplay.replay.report import figures as F

    ea = analysis.events[0]
    a = F.png_bytes(F.sigma_t_figure(ea, title="x"))
    b = F.png_bytes(F.sigma_t_figure(ea, title="x"))
    assert a == b
    assert Image.open(io.BytesIO(a)).size == (2000, 800)  # 1000 px shown, at twice the density


def test_figure5_is_the_sweep_with_the_events_marked(analysis):
    from rigreplay.models import sweep
    from rigreplay.replay.batch_figures import kt_kst_planes
    from rigreplay.replay.batch_table import event_rows, summary_frame
    from rigreplay.replay.report import figures as F

    frame = summary_frame(event_rows(analysis.recording.path, analysis, None))
    (plane,) = kt_kst_planes(frame)
    direct = sweep(analysis.tire, analysis.rig, {"kt_nm_per_rad": plane.kt_nm_per_rad[::9],
                                                  "kst_nm_per_rad": plane.kst_nm_per_rad[::9]},
                   normal_load_n=frame["normal_load_n"][0]).v_star_mps
    np.testing.assert_allclose(plane.v_star_mps[::9, ::9], direct, rtol=1e-9)
    assert plane.marks[0].kst_nm_per_rad == analysis.rig.kst_nm_per_rad
    assert plane.marks[0].kt_nm_per_rad == pytest.approx(frame["kt_effective_nm_per_rad"][0])
    fig = F.figure5(plane)
    mesh = fig.axes[0].collections[0]
    np.testing.assert_allclose(np.ma.filled(mesh.get_array(), np.nan).reshape(plane.v_star_mps.shape),
                               plane.v_star_mps)
    stars = _line(fig, f"{plane.tire}: events")
    assert stars[0, 0] == plane.marks[0].kst_nm_per_rad
    assert "white" in fig.axes[0].get_title()  # what white means, in words
    texts = [t.get_text() for t in fig.axes[0].texts]
    assert any(f"{plane.marks[0].v_star_measured_mps:.2f} m/s" in t for t in texts)  # the measured v* on the plane


@pytest.mark.slow
def test_report_command_writes_one_html_with_every_figure(tmp_path):
    bad = tmp_path / "bad.blf"
    bad.write_bytes(b"not a log at all" * 10)
    out, figs = tmp_path / "r.html", tmp_path / "figs"
    assert main(["report", str(SAMPLES / "tire2_v10.blf"), str(SAMPLES / "tire1_v10.asc"), str(bad),
                 "-o", str(out), "--png", str(figs), "--no-progress"]) == 0
    text = out.read_text()
    pngs = sorted(figs.glob("*.png"))
    # 4 per event (2 events) + v* per test + Figure 4 + a Figure 5 plane per distinct plane (tire1's and tire2's)
    assert len(pngs) == 4 * 2 + 1 + 1 + 2
    ids = re.findall(r'<figure id="([^"]+)"><img src="data:image/png;base64,([^"]+)"', text)
    assert sorted(i for i, _ in ids) == sorted(p.stem for p in pngs)
    for name, b64 in ids:
        im = Image.open(io.BytesIO(base64.b64decode(b64)))
        assert im.size[0] >= 1200, name  # readable on a laptop at twice the density
        if name != "v_star_per_test":  # (its height grows with the number of tests)
            assert im.size == ((2000, 1200) if name.startswith("figure") else (2000, 800)), name
        assert base64.b64decode(b64) == (figs / f"{name}.png").read_bytes()
    assert "bad.blf" in text and "error" in text  # the unreadable log is a row, not a crash
    markup = re.sub(r"data:image/png;base64,[A-Za-z0-9+/=]+", "", text)  # (base64 can spell "http")
    assert "<script src" not in markup and "http" not in markup.split("<body>")[1]  # self-contained (the inline sorter)


def test_report_needs_an_html_name(tmp_path, capsys):
    assert main(["report", str(SAMPLES / "tire2_v10.blf"), "-o", str(tmp_path / "r.pdf")]) == 1
    assert "name it .html" in capsys.readouterr().err


@pytest.mark.slow
def test_batch_writes_report_html_beside_report_md(tmp_path):
    out = tmp_path / "b"
    assert main(["batch", str(SAMPLES / "tire2_v10.blf"), str(SAMPLES / "tire_stiff_v10.blf"), "-o", str(out),
                 "--workers", "1", "--no-progress"]) == 0
    text = (out / "report.html").read_text()
    assert (out / "report.md").exists()
    ids = re.findall(r'<figure id="([^"]+)">', text)
    # tire_stiff is tire2 with another K_T: one plane, both tires' events on it
    assert ids == ["v_star_per_test", "figure4_v_star_against_kt", "figure5_tire2_tire_stiff"]
    assert "tire_stiff_v10.blf" in text and "v* measured [m/s]" in text and "F<sub>z</sub> [N]" in text
    report = (out / "report.md").read_text()
    import polars as pl

    t2 = pl.read_parquet(out / "summary.parquet").filter(pl.col("tire") == "tire2").row(0, named=True)
    cell = (f"| {t2['v_star_measured_mps']:.2f} ({t2['v_star_measured_ci_low_mps']:.2f}.."
            f"{t2['v_star_measured_ci_high_mps']:.2f}) |")
    assert "±" not in report and cell in report  # the table's v* to 0.01 m/s, with its interval


def test_v_star_per_test_labels_rows_by_file_and_draws_nothing_without_v_star():
    from rigreplay.replay.batch_table import summary_frame
    from rigreplay.replay.report import figures as F

    rows = [_rows(file=f"/x/log{i}.blf", tire="t", event=0, status="measured" if meas else "above",
                  v_star_measured_mps=meas, v_star_measured_ci_low_mps=meas and meas - 0.1,
                  v_star_measured_ci_high_mps=meas and meas + 0.1, v_star_model_mps=model)
            for i, (meas, model) in enumerate([(4.7, 4.73), (None, 2.1), (None, None)])]
    fig = F.v_star_per_test_figure(summary_frame(rows))
    ax = fig.axes[0]
    assert [t.get_text() for t in ax.get_yticklabels()] == ["log0.blf #0 (t)", "log1.blf #0 (t)", "log2.blf #0 (t)"]
    model = _line(fig, "t: model")
    assert sorted(model[:, 0].tolist()) == [2.1, 4.73]  # the third test has no v*: no marker


def _rows(**kw):
    """A table row with the columns given, the others None."""
    from rigreplay.replay.batch_table import Row

    return Row(**kw)


def test_figure4_draws_each_distinct_curve_once_and_bounds_as_arrows():
    from rigreplay.replay.batch_figures import KtCurve
    from rigreplay.replay.batch_table import summary_frame
    from rigreplay.replay.report import figures as F

    kt = np.geomspace(2000.0, 80000.0, 20)
    v = 13.0 / (1 + kt / 5000.0)
    curves = [KtCurve("a", kt, v, 2100.0), KtCurve("b", kt, v + 0.001, 2101.0), KtCurve("c", kt, 0.8 * v, 2100.0)]
    frame = summary_frame([
        _rows(file="x/a.blf", tire="a", event=0, status="measured", v_star_measured_mps=4.7,
              v_star_measured_ci_low_mps=4.58, v_star_measured_ci_high_mps=4.82, kt_effective_nm_per_rad=9500.0),
        _rows(file="x/b.blf", tire="b", event=0, status="above", v_star_measured_bound_mps=9.3,
              kt_effective_nm_per_rad=4000.0),
        _rows(file="x/c.blf", tire="c", event=0, status="stable_above_floor", kt_effective_nm_per_rad=50000.0)])
    fig = F.figure4(frame, curves)
    ax = fig.axes[0]
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert [x for x in labels if x.startswith("model")] == ["model: a, b", "model: c"]  # a and b coincide
    assert any("b: v* >= 9.30" in x for x in labels) and any("c: v* <= 1.00" in x for x in labels)
    arrows = [a for a in ax.texts if hasattr(a, "arrow_patch") and a.arrow_patch is not None]
    ups = sorted(a.xy[1] - a.xyann[1] for a in arrows)
    assert len(arrows) == 2 and ups[0] < 0 < ups[1]  # below the floor: down; above the test: up
    (bars,) = [c for c in ax.containers if c.get_label() == "a: measured, 95 %"]
    seg = bars.lines[2][0].get_segments()[0]
    assert np.allclose(sorted(seg[:, 1]), [4.58, 4.82])


def test_report_numbers_have_one_precision_per_unit_and_n():
    from rigreplay.replay.batch_outputs import report_markdown
    from rigreplay.replay.batch_table import summary_frame
    from rigreplay.replay.report.html import summary_table
    from rigreplay.replay.report.numbers import fixed

    assert [fixed(x, "m/s") for x in (4.7, 4.70123, -0.0088612, 0.0, -0.004)] == ["4.70", "4.70", "−0.01", "0.00", "0.00"]
    assert fixed(2106.4, "N") == "2106" and fixed(16.354, "Hz") == "16.4" and fixed(None, "N") == "–"
    assert fixed(0.03, "m/s", signed=True) == "+0.03" and fixed(0.0286, "") == "0.0286"
    rows = [_rows(file=f"x/{i}.blf", tire="t", event=0, status="measured", v_star_measured_mps=4.70 + 0.001 * i,
                  v_star_measured_ci_low_mps=4.58, v_star_measured_ci_high_mps=4.82 + 0.01 * i, v_star_model_mps=4.73,
                  v_star_difference_mps=-0.03 + 0.001 * i, normal_load_n=2106.4) for i in range(3)]
    md = report_markdown(summary_frame(rows))
    assert "| t | 3 | 4.70 (4.58..4.84, n 3) | 4.73 (4.73..4.73, n 3) | −0.03 (−0.15..+0.11, n 3) |" in md
    assert max(len(line) for line in md.splitlines()) <= 100  # a terminal's width
    html = summary_table(summary_frame(rows))
    assert '<td class="" data-v="2106.4">2106</td>' in html and '<td class="" data-v="4.7">4.70</td>' in html
    assert "F<sub>z</sub> [N]" in html and '<table class="summary"' in html


@pytest.mark.slow
def test_batch_outputs_have_a_progress_line(tire2_analysis, tmp_path, capsys):
    from rigreplay.replay.batch_outputs import write_outputs
    from rigreplay.replay.batch_table import event_rows

    write_outputs(event_rows(str(SAMPLES / "tire2_v10.blf"), tire2_analysis, None), tmp_path, progress=True)
    err = capsys.readouterr().err
    assert "writing outputs" in err and "100%|" in err
