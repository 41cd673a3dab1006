"""The .rrd a user opens: read back with rerun's own API, values checked against independent
routes (python-can + cantools for the signals, the TOML for the properties), verified by
``rerun rrd verify``; interrupted exports leave nothing; live replay sends incrementally."""
from __future__ import annotations

import json

import can
import cantools
import numpy as np
import pytest

from rigreplay.decoders.recording import open_recording
from rigreplay.replay.analysis.analyze import analyze, resolve_parameters
from rigreplay.replay.cli import main
from rigreplay.replay.rerun_out.live import replay_live
from rigreplay.replay.rerun_out.sinks import new_stream

from ..conftest import SAMPLES
from .rrd_read import Rrd, rrd_verify


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    out = tmp_path_factory.mktemp("rrd") / "tire2.rrd"
    assert main(["export", str(SAMPLES / "tire2_v10.blf"), "-o", str(out)]) == 0
    rrd = Rrd(out)
    yield out, rrd
    rrd.close()


def test_rrd_verifies(exported):
    out, _ = exported
    res = rrd_verify(out)
    assert res.returncode == 0, res.stderr


@pytest.mark.slow
def test_documented_entities_are_there(exported):
    _, rrd = exported
    ents = rrd.entities()
    for e in ["/signals/ring_speed_radps", "/signals/dyno_speed_mps", "/signals/wheel_speed_radps",
              "/signals/normal_load_n", "/signals/brake_torque_nm", "/event_0/ring_speed_radps/measured",
              "/event_0/ring_speed_radps/model", "/event_0/ring_speed_radps/envelope", "/event_0/sigma_per_s/measured",
              "/event_0/sigma_per_s/model", "/event_0/sigma_per_s/zero", "/events", "/summary"]:
        assert e in ents, e


@pytest.mark.slow
def test_ring_speed_equals_cantools_decode_of_the_log(exported):
    _, rrd = exported
    t, v = rrd.series("/signals/ring_speed_radps")
    db = cantools.database.load_file(str(SAMPLES / "rig.dbc"))
    ref = [(m.timestamp, db.decode_message(m.arbitration_id, m.data)["RingSpeed"])
           for m in can.LogReader(str(SAMPLES / "tire2_v10.blf")) if m.arbitration_id == 0x100]
    t_ref = np.array([x[0] for x in ref])
    np.testing.assert_allclose(v, [x[1] for x in ref], atol=1e-9)
    np.testing.assert_allclose(t, t_ref - t_ref.min() + (t[0]), atol=2e-6)  # rerun keeps ns


@pytest.mark.slow
def test_drum_speed_in_si_and_the_model_v_star_marker(exported):
    _, rrd = exported
    _, v = rrd.series("/signals/dyno_speed_mps")
    assert np.nanmax(v) == pytest.approx(10.0, abs=0.1)  # the log says km/h
    truth = json.loads((SAMPLES / "tire2_v10.blf.truth.json").read_text())
    from rigreplay.replay.rerun_out.plot2d import PX_PER_MPS

    t = rrd.dataset.reader(index=None).to_arrow_table()
    marks = t.column("/event_0/sigma_vs_speed/v_star:Points2D:positions").to_pylist()[0]
    xs = sorted(p[0] / PX_PER_MPS for p in marks)
    assert any(abs(x - truth["v_star_mps"]) < 0.05 for x in xs)  # the model's v* (at the event's load)
    stems = t.column("/event_0/sigma_vs_speed/v_star_stem:LineStrips2D:strips").to_pylist()[0]
    assert all(abs(s[0][1]) < 1e-6 for s in stems)  # each pin stands on sigma = 0
    assert "/event_0/bifurcation" not in {e.rsplit("/", 1)[0] for e in rrd.entities()}  # the old speed index is gone


def test_properties_hold_the_tire_and_rig_files(exported):
    import tomllib

    _, rrd = exported
    props = rrd.properties()
    tire = tomllib.loads((SAMPLES / "tires/tire2.toml").read_text())
    rig = tomllib.loads((SAMPLES / "rig.toml").read_text())
    assert props["property:tire:name"][0] == tire["name"]
    assert props["property:tire:ct_nms_per_rad"][0] == pytest.approx(tire["ct_nms_per_rad"])
    assert props["property:tire:kt_table_tangent_nm_per_rad"] == pytest.approx(tire["kt_table"]["tangent_nm_per_rad"])
    assert props["property:tire:kt_table_deflection_rad"] == pytest.approx(tire["kt_table"]["deflection_rad"])
    assert props["property:rig:kst_nm_per_rad"][0] == pytest.approx(rig["kst_nm_per_rad"])


def test_summary_text_names_both_v_stars(exported):
    _, rrd = exported
    text = rrd.static()["/summary:TextDocument:text"][0]
    assert "tire2" in text and "| v* | 4.7" in text and "| status | measured (linear growth rate)" in text


def test_each_event_states_its_answer_in_a_line_and_in_its_tab(exported):
    """Issue #38.2: the line above the event's plots, and the tab's name, carry the answer - v* measured
    with its interval (as the text output writes it, an independent route: result.measured_text)
    and the model's beside it, labelled so."""
    out, rrd = exported
    text = rrd.static()["/event_0/verdict:TextDocument:text"][0]
    from rigreplay.replay.logs import analyze_log

    (e,) = analyze_log(SAMPLES / "tire2_v10.blf").summary().events
    lo, hi = e.v_star_measured_ci_mps
    assert f"v\\* measured: {e.v_star_measured_mps:.2f} m/s (95 %: {lo:.2f} to {hi:.2f})" in text
    assert f"v\\* of the model: {e.v_star_model_mps:.2f} m/s" in text
    from rigreplay.replay.rerun_out.verdict import tab_name

    assert tab_name(e) == f"event 0 · v* {e.v_star_measured_mps:.2f} m/s"


def test_a_cut_log_says_so_in_its_event_tab(tmp_path):
    """Issue #38.1: the truncated sample's event tab says where the log breaks off (the last frame
    python-can itself reads from the cut file), and its empty spectrogram says why it is empty."""
    import can

    out = tmp_path / "cut.rrd"
    log = SAMPLES / "tire2_truncated.blf"
    assert main(["export", str(log), "-o", str(out)]) == 0
    stamps = []
    try:
        for msg in can.BLFReader(str(log)):
            stamps.append(msg.timestamp)
    except Exception:  # noqa: BLE001 -- python-can stops where the file is cut
        pass
    last = f"t = {stamps[-1] - stamps[0]:.3f} s into the log"
    rrd = Rrd(out)
    try:
        static = rrd.static()
    finally:
        rrd.close()
    text = static["/event_0/verdict:TextDocument:text"][0]
    assert f"⚠ {log}: the log breaks off at {last}" in text.replace("\\", "")
    (label,) = static["/event_0/ring_spectrogram/none:Points2D:labels"]
    assert label.startswith("no spectrogram: the event holds\n") and "after the lock" in label


@pytest.mark.slow
def test_interrupted_export_leaves_no_file(tmp_path, monkeypatch):
    import rigreplay.replay.rerun_out.send as send

    def boom(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(send, "send_summary", boom)
    out = tmp_path / "x.rrd"
    assert main(["export", str(SAMPLES / "tire2_v10.blf"), "-o", str(out)]) == 130
    assert list(tmp_path.iterdir()) == []


def test_export_of_a_log_without_ring_speed_says_which_role(tmp_path, capsys):
    m = tmp_path / "map.toml"
    m.write_text('[roles.ring_speed_radps]\nsources = [{ signal = "RingSensor.Nope" }]\n')
    assert main(["export", str(SAMPLES / "tire2_v10.blf"), "--channels", str(m), "-o", str(tmp_path / "x.rrd")]) == 1
    err = capsys.readouterr().err
    assert "ring_speed_radps" in err and "--channels" in err and "RingSensor.RingSpeed" in err
    assert not (tmp_path / "x.rrd").exists()


@pytest.mark.slow
def test_live_replay_streams_chunks_and_incremental_growth(tmp_path):
    rec = open_recording(SAMPLES / "tire2_v10.mcap")
    tire, rig = resolve_parameters(rec, None, None)
    analysis = analyze(rec, tire, rig)
    out = tmp_path / "live.rrd"
    stream = new_stream(rec.path)
    stream.save(str(out))
    slept = []
    n = replay_live(stream, analysis, pace=1000.0, sleep=slept.append)
    stream.flush()
    stream.disconnect()
    assert n == int(np.ceil(rec.duration_s / 0.1)) + 1
    assert sum(slept) <= rec.duration_s / 1000.0 + 0.01  # never more than the paced wall-clock time
    rrd = Rrd(out)
    try:
        t_live, s_live = rrd.series("/event_0/sigma_per_s/live")
        t_fin, s_fin = rrd.series("/event_0/sigma_per_s/measured")
        assert t_live.size > 20 and t_fin.size > 20
        assert np.all(np.diff(t_live) > 0)  # windows sent once each, in order
        # the causal estimate lags but tells the same story: negative early, positive late
        assert s_live[:5].mean() < 0 < s_live[-5:].mean()
        _, ring = rrd.series("/signals/ring_speed_radps")
        assert ring.size == rec.series["ring_speed_radps"].height
    finally:
        rrd.close()


@pytest.mark.slow
def test_a_gap_in_the_log_is_marked_not_bridged(tmp_path):
    """Drop 0.4 s of frames from a candump log: the .rrd's lines break there and the event log says so."""
    lines = (SAMPLES / "tire1_v10.log").read_text().splitlines()
    t = [float(x.split(")")[0][1:]) for x in lines]
    t0 = t[0]
    kept = [x for x, tt in zip(lines, t, strict=True) if not (1.0 <= tt - t0 < 1.4)]
    log = tmp_path / "gappy.log"
    log.write_text("\n".join(kept) + "\n")
    for suffix in (".manifest.json",):
        (tmp_path / f"gappy.log{suffix}").write_text((SAMPLES / f"tire1_v10.log{suffix}").read_text()
                                                     .replace('"tires/', f'"{SAMPLES}/tires/')
                                                     .replace('"rig.toml"', f'"{SAMPLES}/rig.toml"')
                                                     .replace('"rig.dbc"', f'"{SAMPLES}/rig.dbc"'))
    out = tmp_path / "gappy.rrd"
    assert main(["export", str(log), "-o", str(out)]) == 0
    rrd = Rrd(out)
    try:
        tt, v = rrd.series("/signals/dyno_speed_mps")
        inside = (tt > 0.97) & (tt < 1.41)  # the break sits just after the last sample before the gap
        assert np.isnan(v[inside]).any() and np.isfinite(v[~inside]).mean() > 0.99
        texts = rrd.table("log_time_s", "/events")["/events:TextLog:text"].drop_nulls().to_list()
        assert any("gap in dyno_speed_mps" in str(x) for x in texts)
    finally:
        rrd.close()


def test_sigma_against_speed_view_draws_both_v_stars_where_the_analysis_puts_them(exported):
    """The 2-D sigma(v) picture needs no timeline: its markers sit on sigma = 0 at v* (x = v * scale)."""
    import json

    from rigreplay.replay.rerun_out.plot2d import PX_PER_MPS

    out, rrd = exported
    static = rrd.static()
    xy = np.asarray(static["/event_0/sigma_vs_speed/v_star:Points2D:positions"], float).reshape(-1, 2)
    truth = json.loads((SAMPLES / "tire2_v10.blf.truth.json").read_text())["v_star_mps"]
    assert xy.shape == (2, 2)
    assert np.all(np.abs(xy[:, 0] / PX_PER_MPS - truth) < 0.25)  # model and measured v*, both near the truth
    # 0.03 m/s apart, the two heads would sit on each other on sigma = 0: one above it (y-down), one below
    assert xy[0, 1] < 0 < xy[1, 1] and xy[1, 1] - xy[0, 1] > 20
    bar = np.asarray(static["/event_0/sigma_vs_speed/v_star_interval:LineStrips2D:strips"][0], float)
    lo, hi = sorted(bar[:, 0] / PX_PER_MPS)
    assert lo < xy[1, 0] / PX_PER_MPS < hi  # the 95 % interval around the measured v*
    labels = static["/event_0/sigma_vs_speed/v_star_label:Points2D:labels"]
    assert any("v* model" in x for x in labels) and any("v* measured" in x for x in labels)


def test_the_growth_rate_view_is_ranged_to_the_curves_not_their_band():
    import numpy as np

    from rigreplay.replay.rerun_out.blueprint import sigma_range

    lo, hi = sigma_range(np.array([-1.5, 0.5, 6.3]), np.array([np.nan, -1.4, 5.1]), height_pt=1000)
    assert -1.5 - 1.5 < lo < -1.5 and 6.3 < hi < 6.3 + 1.5  # a tall plot: a 15 % margin around the curves
    lo, hi = sigma_range(np.array([2.0, 3.0]))
    assert lo < 0.0 < hi  # sigma = 0 always in view
    assert sigma_range(np.array([np.nan])) is None
    lo, hi = sigma_range(np.array([-1.5, 0.5, 6.3]), np.array([-1e3, 1e3]) * np.nan)
    assert lo < -1.5 and hi > 6.3


def _labelled_ticks(lo, hi, height_pt):
    """The values the viewer labels on a y axis ranged lo..hi, height_pt tall: multiples of the
    finest power of ten whose lines sit TICK_SPACING_PT apart (egui_plot's grid)."""
    import math

    from rigreplay.replay.rerun_out.blueprint import TICK_SPACING_PT

    k = math.ceil(math.log10(TICK_SPACING_PT * (hi - lo) / height_pt))
    step = 10.0 ** k
    return [a * step for a in range(math.ceil(lo / step), math.floor(hi / step) + 1)]


def test_a_short_growth_rate_view_gets_a_range_with_three_labelled_ticks(tire2_analysis):
    """At 800 x 500 pt the growth-rate plot is SIGMA_PLOT_PT tall: ranged to its curves (-2.6..7.5
    /s on the sample log) its only labelled line is 0; the range is widened to hold three, the
    curves still a third of the plot or more."""
    from rigreplay.replay.rerun_out.blueprint import MIN_DATA_SHARE, SIGMA_PLOT_PT, event_spans

    ea = tire2_analysis.events[0]
    curves = [x for x in (*ea.model.sigma_per_s, *ea.growth.sigma_per_s) if x == x]
    lo, hi = event_spans(tire2_analysis)[0].sigma_range_per_s
    assert lo < min(curves) and max(curves) < hi
    assert len(_labelled_ticks(lo, hi, SIGMA_PLOT_PT)) >= 3
    assert (max(curves) - min(curves)) >= 0.8 * MIN_DATA_SHARE * (hi - lo)
    assert len(_labelled_ticks(min(curves), max(curves), SIGMA_PLOT_PT)) == 1  # what it was


def test_ticked_range_holds_the_data_and_labels_what_fits():
    from rigreplay.replay.rerun_out.blueprint import MIN_DATA_SHARE, ticked_range

    for (lo, hi), n in (((-2.6, 7.5), 3), ((-1.1, 1.1), 3), ((-0.07, 0.5), 2), ((0.0012, 0.0188), 3), ((0.002, 0.009), 2),
                        ((-5.6, 0.9), 2), ((-3.0, 30.0), 1)):
        r0, r1 = ticked_range(lo, hi, height_pt=68.0)
        assert r0 <= lo and hi <= r1
        assert (hi - lo) >= MIN_DATA_SHARE * (r1 - r0) - 1e-12
        assert len(_labelled_ticks(r0, r1, 68.0)) >= n, (lo, hi, r0, r1)
    assert ticked_range(1.0, 1.0, height_pt=68.0) == (1.0, 1.0)


def test_residual_and_spectrogram_views_are_there(exported, tire2_analysis):
    """The residual is measured - model on the model's samples, with +-its RMS; the spectrogram an
    image whose brightest row is the mode the model predicts, the model's modes drawn over it."""
    from rigreplay.replay.analysis.spectrum import ring_spectrogram

    _, rrd = exported
    ents = rrd.entities()
    for e in ["/event_0/ring_residual_radps/residual", "/event_0/ring_residual_radps/rms_upper",
              "/event_0/ring_residual_radps/zero", "/event_0/ring_speed_radps/marks/lock",
              "/event_0/ring_speed_radps/marks/stop", "/marks/drum/brake", "/marks/brake/lock", "/marks/speeds/stop"]:
        assert e in ents, e
    ea = tire2_analysis.events[0]
    frame = tire2_analysis.recording.frame
    t, r = rrd.series("/event_0/ring_residual_radps/residual")
    ring = frame["ring_speed_radps"].to_numpy()[ea.event.i_rest:ea.event.i_end]
    np.testing.assert_allclose(r, ring - ea.model.ring_speed_radps, atol=1e-9, equal_nan=True)
    _, rms = rrd.series("/event_0/ring_residual_radps/rms_upper")
    assert 0 < rms[0] < 0.1 * np.sqrt(np.mean(ring ** 2)) * 2
    static = rrd.static()
    assert "/event_0/ring_spectrogram/image:Image:buffer" in static
    modes = np.asarray(static["/event_0/ring_spectrogram/modes/0:LineStrips2D:strips"][0], float)
    assert modes.shape[1] == 2 and modes.shape[0] > 10
    s = ring_spectrogram(ea, frame)
    peak_hz = s.frequency_hz[np.argmax(s.power_db.mean(axis=1))]
    assert abs(peak_hz - np.nanmedian(s.mode_frequency_hz[:, 0])) < 1.5  # the mode, where the model puts it
    assert s.power_db.max() == 0.0 and s.power_db.min() >= s.floor_db


def test_every_time_plot_marks_the_event_across_its_data(exported, tire2_analysis):
    """A mark is a vertical line (two samples at the lock, NaN after) spanning its plot's data."""
    _, rrd = exported
    ev = tire2_analysis.events[0].event
    t, v = rrd.series("/marks/brake/lock")
    assert abs(t[0] - ev.t_lock_s) < 1e-5 and np.isnan(v[2])
    brake = tire2_analysis.recording.series["brake_torque_nm"]["value"].to_numpy()
    assert v[0] < np.nanmin(brake) and v[1] > np.nanmax(brake)  # the plot is ranged beyond the trace: never clipped


def test_the_default_layout_fits_a_small_window():
    """An event's tab and the summary's above the whole log's plots as tabs (full width for their
    time ticks); every time plot without a legend (its title says it) and with a short title; the
    2-D views bounded to their scenes."""
    import rerun.blueprint as rrb

    from rigreplay.replay.rerun_out.blueprint import EventSpan, Layout, build_blueprint

    bp = build_blueprint(Layout([EventSpan(0, 3.3, 5.7, (-2.0, 7.0), 0.03, 10.5)], {"drum": (0.0, 10.5)}))
    top, bottom = bp.root_container.contents
    assert [c.name for c in top.contents] == ["event 0", "summary"] and isinstance(bottom, rrb.Tabs)

    def views(c):
        return [v for x in c.contents for v in (views(x) if hasattr(x, "kind") else [x])]

    series = [v for v in views(bp.root_container) if isinstance(v, rrb.TimeSeriesView)]
    assert len(series) == 3 + 4 + 1  # the event's three, the whole log's four, the log's own signals
    every = [v for v in series if "/log/**" in str(v.properties.get("contents", "")) or "own signals" in str(v.name)]
    assert len(every) == 1 and "True" in str(every[0].properties["PlotLegend"])  # many series: a legend
    for v in (v for v in series if v not in every):
        assert str(v.properties["PlotLegend"]).count("False") == 1, v.name
        assert len(str(v.name)) <= 62, v.name
    pictures = [v for v in views(top.contents[0]) if isinstance(v, rrb.Spatial2DView)]
    assert len(pictures) == 2 and all("VisualBounds2D" in v.properties for v in pictures)


def test_fit_rrd_has_the_parameters_and_each_fit_with_its_residual(tmp_path):
    """Synthetic fit curves: the fit over the measurement (drawn as points, over the line), the
    residual measured - fitted, and the fitted parameters to three significant figures."""
    from types import SimpleNamespace

    from rigreplay.replay.fit import Parameter
    from rigreplay.replay.fit_output import FitCurve
    from rigreplay.replay.rerun_out.fit_view import write_fit_rrd

    t = np.linspace(3.5, 5.5, 400)
    rec = SimpleNamespace(start_epoch_s=0.0)
    curve = FitCurve("/fit/event_0/drum_speed_mps", "a.blf #0: drum speed [m/s]", "drum_speed_mps", rec, t,
                     10 - 4 * (t - 3.5) + 0.01 * np.sin(40 * t), 10 - 4 * (t - 3.5))
    result = SimpleNamespace(parameters={"mu_s": Parameter("mu_s", "fitted", 0.99549, 0.005973),
                                         "vs": Parameter("vs", "fixed", 10.0, None, "not in --free")},
                             kt_at_lock_nm_per_rad=9315.2, kt_at_lock_sd_nm_per_rad=93.1, drum_residual_rms_mps=0.00283,
                             events=[0], skipped=[])
    out = tmp_path / "fit.rrd"
    write_fit_rrd([curve], out, result=result)
    assert rrd_verify(out).returncode == 0
    rrd = Rrd(out)
    try:
        _, r = rrd.series("/fit/event_0/drum_speed_mps/residual/value")
        np.testing.assert_allclose(r, 0.01 * np.sin(40 * t), atol=1e-9)
        static = rrd.static()
        text = static["/fit/parameters:TextDocument:text"][0]
        assert "| mu_s | 0.995 ± 0.00597 | 0.984 to 1.01 |" in text and "9320 ± 93.1 N m/rad" in text
        assert "vs: fixed, not in --free" in text
        assert "/fit/event_0/drum_speed_mps/fitted:SeriesPoints:colors" in static  # the fit over the measurement
    finally:
        rrd.close()


def test_a_sigma_v_picture_sent_over_another_leaves_none_of_its_parts(tire2_analysis, tmp_path):
    """A live session sends estimates, then the event's final result to the same sigma(v) entity:
    what the final picture does not draw (an earlier 'v* measured: below' label) is cleared."""
    import dataclasses

    import rerun as rr

    from rigreplay.replay.analysis.picture import sigma_of_speed
    from rigreplay.replay.rerun_out.plot2d import send_sigma_of_speed
    from rigreplay.replay.rerun_out.rrd_file import rrd_file

    final = sigma_of_speed(tire2_analysis.events[0])
    assert final.v_star_measured_mps is not None
    early = dataclasses.replace(final, v_star_measured_mps=None, v_star_measured_ci_mps=None, status="below")
    root = "/event_0/sigma_vs_speed"
    path = tmp_path / "two.rrd"
    with rrd_file(path, rr.RecordingStream("rigreplay-test", recording_id="two-pictures")) as stream:
        send_sigma_of_speed(stream, root, early)
        send_sigma_of_speed(stream, root, final)
    rrd = Rrd(path)
    try:
        static = rrd.static()
    finally:
        rrd.close()
    status = static.get(f"{root}/status:Points2D:labels")
    assert not status, status  # cleared
    labels = static[f"{root}/v_star_label:Points2D:labels"]
    assert any("v* measured" in x for x in labels)


def test_every_signal_of_the_log_is_in_the_rrd_under_its_dbc_name(exported, tmp_path):
    """Issue #38.3: every signal of every message the log holds (cantools' own list of the DBC and
    python-can's of the log's ids: an independent route), with the DBC's unit in its name, at the
    log's own samples; --signals limits them."""
    import can
    import cantools

    out, rrd = exported
    db = cantools.database.load_file(str(SAMPLES / "rig.dbc"))
    ids = {m.arbitration_id for m in can.BLFReader(str(SAMPLES / "tire2_v10.blf"))}
    want = {f"/log/{m.name}/{s.name}" for m in db.messages if m.frame_id in ids for s in m.signals}
    assert want and want <= rrd.entities()
    t, v = rrd.series("/log/RingSensor/RingSpeed")
    frames = [m for m in can.BLFReader(str(SAMPLES / "tire2_v10.blf")) if m.arbitration_id == 0x100]
    assert t.size == len(frames)
    np.testing.assert_allclose(v, [db.decode_message(0x100, m.data)["RingSpeed"] for m in frames], atol=1e-9)
    some = tmp_path / "some.rrd"
    assert main(["export", str(SAMPLES / "tire2_v10.blf"), "-o", str(some), "--signals", "RingSensor.*"]) == 0
    got = Rrd(some)
    assert {e for e in got.entities() if e.startswith("/log/")} == {"/log/RingSensor/RingSpeed", "/log/RingSensor/RingTwist"}
    got.close()
