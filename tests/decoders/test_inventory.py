"""decoders/inventory.py: a log's ids, messages and signals against python-can's and cantools' own
reading of a small log written here with them; the saturation share on a signal that sits at the
DBC's maximum for a known share; gaps; ranges from the bits; the decimated copy; MCAP topics."""
from __future__ import annotations


import numpy as np
import pytest

from ..conftest import SAMPLES

DBC = """VERSION ""

NS_ :

BS_:

BU_: T

BO_ 291 Speed: 8 T
 SG_ Wheel : 0|16@1- (0.01,0) [-100|100] "rad/s" T
 SG_ Seq : 16|8@1+ (1,0) [0|255] "" T

BO_ 292 Load: 8 T
 SG_ Force : 0|16@1+ (0.5,0) [0|0] "N" T

BO_ 293 Absent: 8 T
 SG_ X : 0|8@1+ (1,0) [0|255] "" T

CM_ BO_ 291 "Wheel speed, 100 Hz";
"""
T0 = 1_700_000_000.0
N_SPEED, SATURATED = 1000, 250  # Speed frames at 100 Hz; the first SATURATED read the DBC's maximum
GAP = (4.0, 5.0)  # no Load frames in here


def _frames(db):
    import can

    speed, load = db.get_message_by_name("Speed"), db.get_message_by_name("Load")
    out = []
    for i in range(N_SPEED):
        wheel = 100.0 if i < SATURATED else 50.0 * np.sin(i / 50.0)
        out.append(can.Message(timestamp=T0 + i * 0.01, arbitration_id=speed.frame_id, is_extended_id=False,
                               data=speed.encode({"Wheel": round(wheel, 2), "Seq": i % 256})))
    for i in range(500):  # 50 Hz, 10 s, but the gap
        t = i * 0.02 + 0.003
        if not GAP[0] <= t < GAP[1]:
            out.append(can.Message(timestamp=T0 + t, arbitration_id=load.frame_id, is_extended_id=False,
                                   data=load.encode({"Force": 2000.0 + (i % 7)})))
    for i in range(100):  # an id the DBC does not have, 10 Hz
        out.append(can.Message(timestamp=T0 + i * 0.1 + 0.005, arbitration_id=0x7FF, is_extended_id=False,
                               data=bytes(8)))
    return sorted(out, key=lambda m: m.timestamp)


@pytest.fixture(scope="module", params=[".blf", ".asc"])
def small_log(request, tmp_path_factory):
    import can
    import cantools

    folder = tmp_path_factory.mktemp("inventory")
    (folder / "t.dbc").write_text(DBC)
    db = cantools.database.load_string(DBC, database_format="dbc")
    path = folder / f"t{request.param}"
    with can.Logger(str(path)) as log:
        for m in _frames(db):
            log.on_message_received(m)
    return path, folder / "t.dbc", db


def _theirs(path, db):
    """python-can's frames and cantools' decoding: per id (frames, first, last); per signal (n, min, max)."""
    import can

    ids, sig, t0 = {}, {}, None
    for m in can.LogReader(str(path)):
        t0 = m.timestamp if t0 is None else t0
        s = ids.setdefault(m.arbitration_id, [0, m.timestamp - t0, 0.0])
        s[0], s[2] = s[0] + 1, m.timestamp - t0
        try:
            msg = db.get_message_by_frame_id(m.arbitration_id)
        except KeyError:
            continue
        for name, v in db.decode_message(m.arbitration_id, m.data, decode_choices=False).items():
            sig.setdefault(f"{msg.name}.{name}", []).append(float(v))
    return ids, sig


def _inventory(path, dbc, **kw):
    from rigreplay.decoders.inventory import inventory

    return inventory(path, dbc=dbc, **kw)


def test_ids_and_signals_match_python_can_and_cantools(small_log):
    path, dbc, db = small_log
    inv = _inventory(path, dbc)
    ids, sig = _theirs(path, db)
    assert {i.arbitration_id for i in inv.can_ids} == set(ids)
    for i in inv.can_ids:
        n, first, last = ids[i.arbitration_id]
        assert i.n_frames == n
        assert (i.t_first_s, i.t_last_s) == (pytest.approx(first, abs=1e-5), pytest.approx(last, abs=1e-5))
        assert i.rate_hz == pytest.approx((n - 1) / (last - first), rel=1e-4)
    by_id = {i.arbitration_id: i for i in inv.can_ids}
    assert by_id[0x7FF].message is None and by_id[0x7FF].signals == ()
    assert by_id[291].message == "Speed" and by_id[291].comment == "Wheel speed, 100 Hz"
    assert inv.n_frames == sum(n for n, _, _ in ids.values()) and inv.n_error_frames == 0
    got = {s.key: s for s in inv.signals()}
    assert set(got) == set(sig) == {"Speed.Wheel", "Speed.Seq", "Load.Force"}  # 'Absent' sent no frame
    for key, values in sig.items():
        st = got[key].stats
        assert (st.n_samples, st.value_min, st.value_max) == (len(values), pytest.approx(min(values)),
                                                             pytest.approx(max(values)))
        owner, name = key.split(".")
        s = db.get_message_by_name(owner).get_signal_by_name(name)
        assert (got[key].dbc.unit, got[key].dbc.scale, got[key].dbc.offset) == (s.unit or "", s.scale, s.offset)
    assert any("not in the DBC" in n for n in inv.notes)  # SignalDecoder's note, collected


def test_the_saturation_share_and_when(small_log):
    path, dbc, _ = small_log
    st = {s.key: s for s in _inventory(path, dbc).signals()}["Speed.Wheel"].stats
    assert st.at_max.share == pytest.approx(SATURATED / N_SPEED)
    assert (st.at_max.t_first_s, st.at_max.t_last_s) == (pytest.approx(0.0, abs=1e-5),
                                                         pytest.approx((SATURATED - 1) * 0.01, abs=1e-5))
    assert st.at_min.share == 0.0 and st.at_min.t_first_s is None


def test_gaps_and_a_range_from_the_bits(small_log):
    path, dbc, _ = small_log
    got = {s.key: s for s in _inventory(path, dbc).signals()}
    force = got["Load.Force"]
    assert force.stats.n_gaps == 1 and force.stats.gap_longest_s == pytest.approx(GAP[1] - GAP[0] + 0.02, abs=0.021)
    assert force.stats.period_median_s == pytest.approx(0.02, rel=1e-3)
    assert got["Speed.Wheel"].stats.n_gaps == 0
    # [0|0] in the DBC is "no range": the bits say it (16 unsigned bits of 0.5 N)
    assert (force.dbc.range_from, force.dbc.minimum, force.dbc.maximum) == ("bits", 0.0, 65535 * 0.5)
    assert (got["Speed.Wheel"].dbc.range_from, got["Speed.Wheel"].dbc.maximum) == ("dbc", 100.0)


def test_the_decimated_copy_and_a_window(small_log):
    path, dbc, _ = small_log
    inv = _inventory(path, dbc, trace_samples=64)
    for s in inv.signals():
        tr, st = s.trace, s.stats
        assert tr.t_s.size <= 64 and tr.per_bucket & (tr.per_bucket - 1) == 0  # a power of two
        assert (tr.lo.min(), tr.hi.max()) == (st.value_min, st.value_max)
        assert np.all(np.diff(tr.t_s) > 0) and np.all((tr.lo <= tr.mean) & (tr.mean <= tr.hi))
    full = {s.key: s for s in _inventory(path, dbc).signals()}
    assert full["Speed.Wheel"].trace.per_bucket == 1 and full["Speed.Wheel"].trace.t_s.size == N_SPEED
    part = {s.key: s for s in _inventory(path, dbc, window_s=(2.0, 3.0)).signals()}
    assert part["Speed.Wheel"].stats.n_samples == pytest.approx(100, abs=1)
    assert part["Speed.Wheel"].stats.t_first_s >= 2.0 and part["Speed.Wheel"].stats.t_last_s <= 3.0


def test_mcap_topics_and_fields():
    from rigreplay.decoders.mcap_log import read_mcap

    path = SAMPLES / "tire2_v10.mcap"
    inv = _inventory(path, None)
    log = read_mcap(path)
    assert inv.family == "mcap" and {tp.topic for tp in inv.topics} == set(log.topics)
    for tp in inv.topics:
        frame = log.topics[tp.topic]
        assert tp.n_messages == frame.height
        for f in tp.fields:
            col = frame[f.name].drop_nulls()
            assert (f.stats.n_samples, f.stats.value_min, f.stats.value_max) == (col.len(), col.min(), col.max())
            assert f.dbc is None and f.stats.at_max is None


def test_a_damaged_log_keeps_what_it_read_and_says_where():
    inv = _inventory(SAMPLES / "tire2_truncated.blf", None)
    assert inv.n_frames > 1000 and any("keeping the" in n for n in inv.notes)


def test_a_can_log_without_a_dbc_lists_its_ids(tmp_path, small_log):
    import shutil

    path, _, _ = small_log
    alone = tmp_path / path.name
    shutil.copy(path, alone)
    inv = _inventory(alone, None)
    assert inv.dbc is None and len(inv.can_ids) == 3 and inv.signals() == []
    assert any("no DBC" in n for n in inv.notes)
