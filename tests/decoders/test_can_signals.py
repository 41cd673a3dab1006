"""Frames -> signals: id matching (extended bit, J1939 PGN), counts of what was not decoded,
all checked against cantools' own lookups and decode_message."""
from __future__ import annotations

import cantools
import numpy as np
import polars as pl
import pytest

from rigreplay.decoders.can_frames import FRAME_SCHEMA, read_frames
from rigreplay.decoders.can_signals import DbcError, DecodeWarning, decode_can, load_dbc, pgn_of

from ..conftest import EXTERNAL, SAMPLES


def frames_of(rows):
    return pl.DataFrame([{"t_s": float(i), "channel": "0", "is_fd": False, "is_remote_frame": False,
                          "is_error_frame": False, **r} for i, r in enumerate(rows)], schema=FRAME_SCHEMA)


def test_sample_log_decodes_like_cantools_per_frame():
    db = load_dbc(SAMPLES / "rig.dbc")
    frames = read_frames(SAMPLES / "tire2_v10.blf")
    log = decode_can(frames, db)
    for name, table in log.messages.items():
        m = db.get_message_by_name(name)
        sub = frames.filter((pl.col("arbitration_id") == m.frame_id))
        ref = [m.decode(p, decode_choices=False) for p in sub["payload"].to_list()[:300]]
        for s in m.signals:
            got = table[s.name].to_numpy()[:300]
            want = np.array([r.get(s.name, np.nan) for r in ref], float)
            np.testing.assert_allclose(got, want, rtol=0, atol=1e-12, err_msg=f"{name}.{s.name}")


def test_extended_flag_separates_equal_numeric_ids(tmp_path):
    """A DBC id with bit 31 set is an extended frame: a standard frame with the same number is not it."""
    dbc = tmp_path / "two.dbc"
    dbc.write_text('VERSION ""\nBS_:\nBU_: A\n'
                   'BO_ 256 Std: 2 A\n SG_ S : 0|16@1+ (1,0) [0|65535] "" A\n'
                   'BO_ 2147483904 Ext: 2 A\n SG_ E : 0|16@1+ (2,0) [0|131070] "" A\n')
    db = load_dbc(dbc)
    assert {m.name: (m.frame_id, m.is_extended_frame) for m in db.messages} == {"Std": (256, False), "Ext": (256, True)}
    frames = frames_of([{"arbitration_id": 256, "is_extended_id": False, "dlc": 2, "payload": b"\x05\x00"},
                        {"arbitration_id": 256, "is_extended_id": True, "dlc": 2, "payload": b"\x05\x00"}])
    log = decode_can(frames, db)
    assert log.messages["Std"]["S"].to_list() == [5.0]
    assert log.messages["Ext"]["E"].to_list() == [10.0]


@pytest.mark.skipif(not (EXTERNAL / "cantools-dbc/j1939.dbc").exists(), reason="external DBCs absent")
def test_j1939_matches_by_pgn_whatever_the_source_address_and_priority():
    from cantools.j1939 import frame_id_pack, frame_id_unpack, pgn_from_frame_id

    db = load_dbc(EXTERNAL / "cantools-dbc/j1939.dbc")
    rng = np.random.default_rng(3)
    ids = rng.integers(0, 1 << 29, 400)
    np.testing.assert_array_equal(pgn_of(ids), [pgn_from_frame_id(int(i)) for i in ids])
    rows, want = [], []
    for m in db.messages:
        u = frame_id_unpack(m.frame_id)
        for sa, prio in ((0x00, 3), (0x42, 6), (0xFE, 7)):
            fid = frame_id_pack(prio, u.reserved, u.data_page, u.pdu_format, u.pdu_specific, sa)
            payload = bytes(rng.integers(0, 256, 8, dtype=np.uint8))
            rows.append({"arbitration_id": fid, "is_extended_id": True, "dlc": 8, "payload": payload})
            want.append((m.name, m.decode(payload, decode_choices=False)))
    log = decode_can(frames_of(rows), db)
    for name in {n for n, _ in want}:
        ref = [r for n, r in want if n == name]
        for s in db.get_message_by_name(name).signals:
            np.testing.assert_allclose(log.messages[name][s.name].to_numpy(), [r[s.name] for r in ref])
    assert log.unknown_ids == {}


def test_unknown_ids_and_short_frames_are_counted_and_warned():
    db = load_dbc(SAMPLES / "rig.dbc")
    frames = frames_of([{"arbitration_id": 0x7FF, "is_extended_id": False, "dlc": 8, "payload": bytes(8)},
                        {"arbitration_id": 0x7FF, "is_extended_id": False, "dlc": 8, "payload": bytes(8)},
                        {"arbitration_id": 0x100, "is_extended_id": False, "dlc": 2, "payload": b"\x10\x00"},
                        {"arbitration_id": 0x100, "is_extended_id": False, "dlc": 8, "payload": bytes(8)}])
    with pytest.warns(DecodeWarning) as rec:
        log = decode_can(frames, db, source="x.blf")
    text = " ".join(str(w.message) for w in rec)
    assert "0x7FF (2)" in text and "RingSensor (1)" in text
    assert log.unknown_ids == {0x7FF: 2} and log.short_frames == {"RingSensor": 1}
    ring = log.messages["RingSensor"]
    assert ring["RingSpeed"].to_list() == [pytest.approx(0.032), 0.0]  # 0x0010 * 0.002 fits in 2 bytes
    assert np.isnan(ring["RingTwist"][0])  # needs bytes 2-3: absent, not zero


@pytest.mark.parametrize("text", ["this is not a dbc", "BO_ 1 X: 8 A\n SG_ broken"])
def test_unloadable_dbc_is_a_clear_error(tmp_path, text):
    f = tmp_path / "bad.dbc"
    f.write_text(text)
    try:
        cantools.database.load_file(str(f), strict=False)
    except Exception:
        with pytest.raises(DbcError, match="bad.dbc: not a loadable DBC"):
            load_dbc(f)
    else:
        pytest.skip("cantools accepts this text")


def test_frames_grouped_in_one_compiled_pass_as_numpy_groups_them():
    """``group_by_message`` (plain ids: one pass without the GIL) gives each message's frames, in
    log order, and the unknown ones, as the numpy route (``_match`` + a stable sort) does; error
    and remote frames are in no group; the same standard and extended number are two messages."""
    from rigreplay.decoders.can_signals import SignalDecoder
    from rigreplay.decoders.fast_can.common import RawFrames

    db = load_dbc(SAMPLES / "rig.dbc")
    dec = SignalDecoder(db)
    rng = np.random.default_rng(5)
    n = 5000
    ids = np.array([m.frame_id for m in db.messages] + [0x7FF, 0x123], np.uint32)[rng.integers(0, len(db.messages) + 2, n)]
    ext = rng.random(n) < 0.3
    raw = RawFrames(np.arange(n, dtype=float), np.zeros(n, np.int64), ("0",), ids, ext, np.zeros(n, bool),
                    rng.random(n) < 0.05, rng.random(n) < 0.05, np.full(n, 8, np.uint8), np.zeros(8 * n, np.uint8),
                    np.arange(n + 1, dtype=np.int64) * 8)
    compiled, unknown = dec._grouped(raw)
    dec.j1939 = [0]  # the numpy route (taken for DBCs with J1939 messages)
    dec.pgn = [-1] * len(dec.messages)
    numpy_route, unknown_np = dec._grouped(raw)
    data = ~raw.is_error_frame & ~raw.is_remote_frame
    for k in range(len(dec.messages)):
        got, want = compiled(k), numpy_route(k)
        assert (got is None) == (want is None), k
        if got is not None:
            np.testing.assert_array_equal(got, want)
            assert data[got].all() and (np.diff(got) > 0).all()
    np.testing.assert_array_equal(unknown, unknown_np)
    keys = {(m.frame_id, bool(m.is_extended_frame)) for m in db.messages}
    assert unknown.size and not {(int(ids[i]), bool(ext[i])) for i in unknown} & keys
