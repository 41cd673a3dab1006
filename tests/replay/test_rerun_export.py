"""The .rrd a user opens: read back with rerun's own API, values checked against independent
routes (python-can + cantools for the signals, the TOML for the properties), verified by
``rerun rrd verify``; interrupted exports leave nothing; live replay sends incrementally."""
from __future__ import annotations

import json
import warnings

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


def test_documented_entities_are_there(exported):
    _, rrd = exported
    ents = rrd.entities()
    for e in ["/signals/ring_speed_radps", "/signals/dyno_speed_mps", "/signals/wheel_speed_radps",
              "/signals/normal_load_n", "/signals/brake_torque_nm", "/event_0/ring_speed_radps/measured",
              "/event_0/ring_speed_radps/model", "/event_0/ring_speed_radps/envelope", "/event_0/sigma_per_s/measured",
              "/event_0/sigma_per_s/model", "/event_0/sigma_per_s/zero", "/events", "/summary"]:
        assert e in ents, e


def test_ring_speed_equals_cantools_decode_of_the_log(exported):
    _, rrd = exported
    t, v = rrd.series("/signals/ring_speed_radps")
    db = cantools.database.load_file(str(SAMPLES / "rig.dbc"))
    ref = [(m.timestamp, db.decode_message(m.arbitration_id, m.data)["RingSpeed"])
           for m in can.LogReader(str(SAMPLES / "tire2_v10.blf")) if m.arbitration_id == 0x100]
    t_ref = np.array([x[0] for x in ref])
    np.testing.assert_allclose(v, [x[1] for x in ref], atol=1e-9)
    np.testing.assert_allclose(t, t_ref - t_ref.min() + (t[0]), atol=2e-6)  # rerun keeps ns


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
    assert all(abs(p[1]) < 1e-6 for p in marks)  # on sigma = 0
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


def test_live_replay_streams_chunks_and_incremental_growth(tmp_path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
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
        texts = rrd.table("log_time_s")["/events:TextLog:text"].drop_nulls().to_list()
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
    assert xy.shape == (2, 2) and np.allclose(xy[:, 1], 0.0)
    assert np.all(np.abs(xy[:, 0] / PX_PER_MPS - truth) < 0.25)  # model and measured v*, both near the truth
    labels = static["/event_0/sigma_vs_speed/v_star_label:Points2D:labels"]
    assert any("v* model" in x for x in labels) and any("v* measured" in x for x in labels)


def test_the_growth_rate_view_is_ranged_to_the_curves_not_their_band():
    import numpy as np

    from rigreplay.replay.rerun_out.blueprint import sigma_range

    lo, hi = sigma_range(np.array([-1.5, 0.5, 6.3]), np.array([np.nan, -1.4, 5.1]))
    assert -1.5 - 1.5 < lo < -1.5 and 6.3 < hi < 6.3 + 1.5  # a 15 % margin around the curves
    lo, hi = sigma_range(np.array([2.0, 3.0]))
    assert lo < 0.0 < hi  # sigma = 0 always in view
    assert sigma_range(np.array([np.nan])) is None
