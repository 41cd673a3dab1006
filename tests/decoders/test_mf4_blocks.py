"""The direct MF4 block reader (decoders/mf4_layout.py, fast_can/mf4_blocks.py)
gives python-can's MF4Reader's frames (an independent route: asammdf's block reader under it),
frame for frame, on files python-can's MF4Writer wrote: uncompressed, deflate and transposed
deflate data, one block or a list of many, data / remote / error frames, standard / extended
ids, CAN FD, two bus channels, timestamps out of order; on the sample rig log written as MF4; on
any MF4 under ../shared/external. A file it does not read is declined (None), never guessed; a
damaged one keeps the frames of its intact blocks and says where it is damaged."""
from __future__ import annotations

import struct
import warnings
from pathlib import Path

import numpy as np
import pytest

can = pytest.importorskip("can")
pytest.importorskip("asammdf")

from rigreplay.decoders.can_frames import TruncatedLogWarning, _read_with_python_can, frames_table, read_frames  # noqa: E402,E501
from rigreplay.decoders.errors import CorruptLogError  # noqa: E402
from rigreplay.decoders.fast_can.mf4_blocks import read_direct  # noqa: E402

from ..conftest import EXTERNAL, SAMPLES  # noqa: E402
from .test_mf4_arrays import _mixed  # noqa: E402


def _write(path: Path, messages, *, compression: int = 2, fragment_bytes: int | None = None) -> Path:
    w = can.MF4Writer(str(path), compression_level=compression)
    if fragment_bytes:  # asammdf's data block size (4 MB by default): small, for a list of many blocks
        w._mdf.configure(write_fragment_size=fragment_bytes)
    for m in messages:
        w.on_message_received(m)
    w.stop()
    return path


def _reference(path: Path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return _read_with_python_can(path)


def _assert_same(path: Path, n: int | None = None):
    ours = read_direct(path)
    assert ours is not None, "the direct reader declined"
    assert ours.incomplete is None
    got, ref = frames_table(ours), _reference(path)
    assert got.height == ref.height and (n is None or got.height == n)
    for c in ref.columns:
        assert got[c].to_list() == ref[c].to_list(), c
    return got


def _block_ids(path: Path) -> set[bytes]:
    raw = path.read_bytes()
    return {raw[i:i + 4] for i in range(0, len(raw) - 4, 8) if raw[i:i + 2] == b"##"}


@pytest.mark.parametrize("compression", [0, 1, 2])
def test_every_kind_of_frame_equals_python_cans_reader(tmp_path, compression):
    got = _assert_same(_write(tmp_path / "m.mf4", _mixed(300, seed=compression), compression=compression), 300)
    assert got["is_remote_frame"].sum() > 5 and got["is_error_frame"].sum() > 5 and got["is_fd"].sum() > 5
    assert got["is_extended_id"].sum() > 5 and got["channel"].n_unique() == 2


@pytest.mark.parametrize("compression", [0, 2])
def test_a_list_of_many_data_blocks(tmp_path, compression):
    path = _write(tmp_path / "l.mf4", _mixed(600, seed=3), compression=compression, fragment_bytes=2000)
    assert b"##DL" in _block_ids(path)
    _assert_same(path, 600)


def test_groups_merge_as_python_cans_heap_merge_with_timestamps_out_of_order(tmp_path):
    msgs = _mixed(400, seed=5)
    rng = np.random.default_rng(5)
    for m in msgs:  # jitter of ±2 ms on 1 ms steps: each group's times go back now and then; ties too
        m.timestamp = round(m.timestamp + float(rng.uniform(-2e-3, 2e-3)), 3)
    _assert_same(_write(tmp_path / "o.mf4", msgs), 400)


def test_the_sample_rig_log_written_as_mf4(tmp_path):
    src = list(can.LogReader(str(SAMPLES / "tire1_v10.log")))[:3000]
    got = _assert_same(_write(tmp_path / "s.mf4", src), 3000)
    assert got["payload"].to_list() == [bytes(m.data) for m in src]


@pytest.mark.slow
def test_a_simulated_rig_log_written_as_mf4(simulated_mf4):
    """The project's simulator writing MF4 (through python-can's MF4Writer): seconds to simulate."""
    assert _assert_same(simulated_mf4).height > 10000


def test_the_whole_read_path_takes_it_without_asammdf(tmp_path, monkeypatch):
    path = _write(tmp_path / "w.mf4", _mixed(200, seed=7))
    from rigreplay.decoders.fast_can import mf4

    monkeypatch.setattr(mf4, "read_with_asammdf", lambda p: pytest.fail("asammdf's route taken"))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert read_frames(path).height == 200


def _externals():
    return sorted(p for p in EXTERNAL.rglob("*") if p.suffix.lower() in (".mf4", ".mdf")) if EXTERNAL.exists() else []


@pytest.mark.parametrize("path", _externals() or [None], ids=lambda p: p.name if p else "none")
def test_mf4_files_of_other_projects(path):
    if path is None:
        pytest.skip("no MF4 file under ../shared/external")
    ours = read_direct(path)
    if ours is None:  # declined: the asammdf / python-can route takes it (never a guess)
        pytest.skip(f"{path.name}: the direct reader declines it")
    got, ref = frames_table(ours), _reference(path)
    for c in ref.columns:
        assert got[c].to_list() == ref[c].to_list(), c


@pytest.mark.slow
def test_a_cut_file_is_declined_and_reported_by_the_layout_reason(tmp_path, monkeypatch):
    """Cut before its channel layout, a file is an error at once: no child process for asammdf and
    python-can, which cannot read it either (checked on one of the cuts)."""
    from rigreplay.decoders.fast_can import mf4

    raw = _write(tmp_path / "t.mf4", _mixed(200, seed=8)).read_bytes()
    for frac in (0.3, 0.6, 0.95):
        cut = tmp_path / f"cut{frac}.mf4"
        cut.write_bytes(raw[:int(len(raw) * frac)])
        assert read_direct(cut) is None  # the channel layout lies after the data: nothing is known
        with monkeypatch.context() as m:
            m.setattr(mf4, "_in_child", lambda *a: pytest.fail("a child process was started"))
            with warnings.catch_warnings(), pytest.raises(CorruptLogError, match="past the end of the file.*channel "
                                                                                 "layout.*nothing could be read"):
                warnings.simplefilter("ignore")
                read_frames(cut)
    with warnings.catch_warnings(), pytest.raises(CorruptLogError):  # asammdf and python-can: nothing either
        warnings.simplefilter("ignore")
        mf4.read_with_asammdf(tmp_path / "cut0.6.mf4")


def _dz_blocks(raw: bytes) -> list[tuple[int, int]]:
    """(offset, records) of the DZ blocks of a file of records of 84 bytes (python-can's data frames)."""
    out, at = [], 0
    while (at := raw.find(b"##DZ", at)) >= 0:
        org_len = struct.unpack_from("<Q", raw, at + 24 + 8)[0]
        out.append((at, org_len // 84))
        at += 4
    return out


def test_a_corrupt_data_block_loses_its_records_and_says_where(tmp_path):
    msgs = [m for m in _mixed(600, seed=9) if not (m.is_remote_frame or m.is_error_frame)]
    raw = bytearray(_write(tmp_path / "d.mf4", msgs, fragment_bytes=84 * 50).read_bytes())
    ref = _reference(tmp_path / "d.mf4")
    blocks = _dz_blocks(bytes(raw))
    assert len(blocks) > 3
    at, lost = blocks[2]
    before = sum(r for _, r in blocks[:2])
    raw[at + 24 + 24 + 10: at + 24 + 24 + 40] = bytes(30)  # inside the compressed stream
    (tmp_path / "bad.mf4").write_bytes(bytes(raw))
    ours = read_direct(tmp_path / "bad.mf4")
    assert ours is not None and f"byte {at}" in ours.incomplete and "declares" in ours.incomplete
    keep = np.r_[0:before, before + lost:ref.height]
    got = frames_table(ours)
    for c in ref.columns:
        assert got[c].to_list() == ref[c].gather(keep).to_list(), c
    with pytest.warns(TruncatedLogWarning, match=f"byte {at}"):
        assert read_frames(tmp_path / "bad.mf4").height == len(keep)


def test_a_cut_data_block_with_the_layout_intact(tmp_path):
    """A data block whose stated length runs past the end of the file (the layout kept, as when a
    logger writes it first): the records before it are kept, the cut block and after are lost."""
    msgs = [m for m in _mixed(300, seed=10) if not (m.is_remote_frame or m.is_error_frame)]
    raw = bytearray(_write(tmp_path / "c.mf4", msgs, fragment_bytes=84 * 40).read_bytes())
    ref = _reference(tmp_path / "c.mf4")
    blocks = _dz_blocks(bytes(raw))
    at, _ = blocks[-1]
    raw[at + 8: at + 16] = struct.pack("<Q", len(raw))  # its length now leads past the end
    (tmp_path / "cut.mf4").write_bytes(bytes(raw))
    ours = read_direct(tmp_path / "cut.mf4")
    kept = sum(r for _, r in blocks[:-1])
    assert ours is not None and ours.t_s.size == kept and f"byte {at}" in ours.incomplete
    assert frames_table(ours)["t_s"].to_list() == ref["t_s"].to_list()[:kept]


def test_what_it_does_not_read_is_declined(tmp_path):
    path = _write(tmp_path / "x.mf4", _mixed(100, seed=11))
    raw = bytearray(path.read_bytes())
    assert read_direct(path) is not None
    at = _dz_blocks(bytes(raw))[0][0]
    raw[at + 24 + 2] = 3  # zip type 3: transposed zstd (MDF 4.2), not python's zlib
    (tmp_path / "zstd.mf4").write_bytes(bytes(raw))
    assert read_direct(tmp_path / "zstd.mf4") is None
    unfinished = bytearray(path.read_bytes())
    unfinished[:8] = b"UnFinMF "
    (tmp_path / "u.mf4").write_bytes(bytes(unfinished))
    assert read_direct(tmp_path / "u.mf4") is None
    (tmp_path / "z.mf4").write_bytes(b"MDF     4.10    " + bytes(100))
    assert read_direct(tmp_path / "z.mf4") is None


def test_a_log_of_one_group_in_batches_is_the_same_log(tmp_path, monkeypatch):
    """The format's batches reader (bounded memory): several batches of whole data blocks, the same
    frames as python-can's; a damaged block noted once, on the last batch."""
    from rigreplay.decoders.can_frames import iter_frames
    from rigreplay.decoders.fast_can import mf4_blocks

    monkeypatch.setattr(mf4_blocks, "BATCH_RECORDS", 120)
    msgs = list(can.LogReader(str(SAMPLES / "tire1_v10.log")))[:700]  # the rig's messages: the DBC decodes them
    path = _write(tmp_path / "b.mf4", msgs, fragment_bytes=84 * 50)
    ref = _reference(path)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        batches = list(iter_frames(path))
    assert len(batches) > 3 and all(b.incomplete is None for b in batches)
    got = read_frames(path)
    for c in ref.columns:
        assert got[c].to_list() == ref[c].to_list(), c
    raw = bytearray(path.read_bytes())
    at = _dz_blocks(bytes(raw))[1][0]
    raw[at + 60: at + 90] = bytes(30)
    (tmp_path / "bad.mf4").write_bytes(bytes(raw))
    with pytest.warns(TruncatedLogWarning, match=f"byte {at}"):
        batches = list(iter_frames(tmp_path / "bad.mf4"))
    assert [b.incomplete is None for b in batches] == [True] * (len(batches) - 1) + [False]
    from rigreplay.decoders.can_signals import decode_can, load_dbc

    db = load_dbc(SAMPLES / "rig.dbc")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        whole = decode_can(read_frames(tmp_path / "bad.mf4"), db, source="x", as_arrays=True)
        streamed = decode_can(iter_frames(tmp_path / "bad.mf4"), db, source="x", as_arrays=True, ahead=True)
    assert whole.messages.keys() == streamed.messages.keys() and len(whole.messages) >= 3
    for name, cols in whole.messages.items():
        for k in cols:
            np.testing.assert_array_equal(np.asarray(cols[k]), np.asarray(streamed.messages[name][k]))


def test_a_header_start_time_with_a_time_zone_offset(tmp_path):
    """The start time as python-can's reader computes it (asammdf's datetime of the header's
    nanoseconds) when the header gives a zone offset rather than local time."""
    raw = bytearray(_write(tmp_path / "h.mf4", _mixed(50, seed=13)).read_bytes())
    hd_data = 64 + 24 + 6 * 8  # ##HD at 64: its header, six links, then the start time
    struct.pack_into("<hhB", raw, hd_data + 8, 120, 60, 2)  # +2 h, +1 h daylight saving, "offset valid"
    (tmp_path / "tz.mf4").write_bytes(bytes(raw))
    _assert_same(tmp_path / "tz.mf4", 50)


def test_a_member_the_group_lacks_takes_python_cans_message_default(tmp_path):
    """No IDE member: python-can's Message says extended (its default); no BusChannel: no channel."""
    raw = _write(tmp_path / "f.mf4", _mixed(120, seed=14)).read_bytes()
    for name, other in ((b"CAN_DataFrame.IDE\0", b"CAN_DataFrame.IDX\0"), (b"CAN_ErrorFrame.IDE\0", b"CAN_ErrorFrame.IDX\0"),
                        (b"CAN_DataFrame.BusChannel\0", b"CAN_DataFrame.BusChanneX\0")):
        assert raw.count(name) == 1
        raw = raw.replace(name, other)
    (tmp_path / "g.mf4").write_bytes(raw)
    got = _assert_same(tmp_path / "g.mf4", 120)
    assert got["is_extended_id"].sum() > got["is_extended_id"].len() // 2 and got["channel"].null_count() > 20
