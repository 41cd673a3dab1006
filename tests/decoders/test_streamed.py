"""Streamed decoding: a BLF read a group of containers at a time, decoded a batch at a time and
written a slice at a time gives what python-can, cantools and the whole-log path give."""
from __future__ import annotations

import zlib

import can
import cantools
import numpy as np
import polars as pl
import pytest

from rigreplay.decoders import recording
from rigreplay.decoders.can_frames import iter_frames, read_frames
from rigreplay.decoders.can_signals import decode_can, load_dbc
from rigreplay.decoders.fast_can import blf_containers
from rigreplay.decoders.fast_can.blf import blf_batches
from rigreplay.decoders.fast_can.common import concat_frames

from ..conftest import SAMPLES


def _messages(n: int, seed: int = 3) -> list[can.Message]:
    """Classic, extended, remote, error and CAN FD frames (up to 64 bytes) in one log."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        kind = rng.integers(0, 10)
        t = 1_700_000_000.0 + i * 1e-4
        if kind == 0:
            out.append(can.Message(timestamp=t, arbitration_id=0x123, is_remote_frame=True, dlc=4, channel=1))
        elif kind == 1:
            out.append(can.Message(timestamp=t, is_error_frame=True, channel=1))
        elif kind == 2:
            size = int(rng.choice([12, 24, 48, 64]))
            out.append(can.Message(timestamp=t, arbitration_id=0x18FF0001, is_extended_id=True, is_fd=True,
                                   bitrate_switch=True, data=rng.integers(0, 256, size).astype(np.uint8).tobytes(),
                                   channel=2))
        else:
            out.append(can.Message(timestamp=t, arbitration_id=int(rng.integers(0, 0x7FF)), channel=1,
                                   data=rng.integers(0, 256, int(rng.integers(0, 9))).astype(np.uint8).tobytes()))
    return out


@pytest.fixture(scope="module")
def many_containers(tmp_path_factory):
    """A BLF of 20 000 frames in ~4 kB containers (python-can's writer cuts objects across them)."""
    path = tmp_path_factory.mktemp("blf") / "many.blf"
    with can.BLFWriter(str(path), max_container_size=4096) as w:
        for m in _messages(20_000):
            w.on_message_received(m)
    return path


def _python_can(path):
    return list(can.LogReader(str(path)))


def _assert_same_frames(raw, ref):
    assert raw.t_s.size == len(ref)
    np.testing.assert_array_equal(raw.t_s, [m.timestamp for m in ref])
    assert raw.arbitration_id.tolist() == [m.arbitration_id for m in ref]
    assert raw.is_fd.tolist() == [m.is_fd for m in ref]
    assert raw.is_remote_frame.tolist() == [m.is_remote_frame for m in ref]
    assert raw.is_error_frame.tolist() == [m.is_error_frame for m in ref]
    assert raw.dlc.tolist() == [m.dlc for m in ref]
    assert [raw.channel_names[c] for c in raw.channel_code] == [str(m.channel) for m in ref]
    got = [bytes(raw.payload[a:b]) for a, b in zip(raw.offsets[:-1], raw.offsets[1:], strict=True)]
    assert got == [bytes(m.data) for m in ref]


@pytest.mark.parametrize("group_bytes", [1, 3000, 50_000, 1 << 30])
def test_blf_in_groups_gives_python_cans_frames(many_containers, group_bytes):
    raw = many_containers.read_bytes()
    batches = list(blf_batches(raw, many_containers, group_bytes=group_bytes))
    n_containers = len(blf_containers.containers(raw, 144)[0])
    assert n_containers > 100
    if group_bytes == 1:
        assert len(batches) == n_containers  # a batch per container
    else:
        assert 1 <= len(batches) <= max(1, -(-len(raw) // group_bytes))
    _assert_same_frames(concat_frames(batches), _python_can(many_containers))


def test_read_frames_streams_a_log_of_many_groups(many_containers, monkeypatch):
    monkeypatch.setattr(blf_containers, "GROUP_BYTES", 8192)
    batches = list(iter_frames(many_containers))
    assert len(batches) > 5
    assert all(b.expected_frames == 20_000 for b in batches)  # the header's object count
    frames = read_frames(many_containers)
    ref = _python_can(many_containers)
    assert frames.height == len(ref)
    assert frames["payload"].to_list() == [bytes(m.data) for m in ref]


def test_damaged_container_mid_stream_loses_only_its_own_frames(many_containers, tmp_path):
    """One container's zlib data garbled in the middle of a log read a container per group:
    the frames of every other container are kept, and the warning says where."""
    raw = bytearray(many_containers.read_bytes())
    bodies, _, _ = blf_containers.containers(bytes(raw), 144)
    method, body, end, _ = bodies[len(bodies) // 2]
    start = end - len(body)
    raw[start + 40:start + 60] = b"\xff" * 20  # inside the deflate stream
    cut = tmp_path / "damaged.blf"
    cut.write_bytes(bytes(raw))
    with pytest.raises(zlib.error):
        zlib.decompress(bytes(raw[start:end]))
    ref = _python_can(many_containers)
    whole = concat_frames(list(blf_batches(bytes(raw), cut, group_bytes=1 << 30)))
    streamed = concat_frames(list(blf_batches(bytes(raw), cut, group_bytes=1)))
    assert streamed.incomplete and "corrupt container" in streamed.incomplete
    np.testing.assert_array_equal(streamed.t_s, whole.t_s)  # grouping does not change what is read
    per_container = len(ref) / len(bodies)
    assert len(ref) - 3 * per_container < streamed.t_s.size < len(ref)
    assert set(streamed.t_s.tolist()) <= {m.timestamp for m in ref}


@pytest.mark.parametrize("group_bytes", [3000, 1 << 30])
def test_containers_inflated_in_place_give_the_frames_of_inflating_each(many_containers, tmp_path, monkeypatch,
                                                                         group_bytes):
    """A group inflated straight into its buffer (``DirectGroup``) and container by container
    (``inflate``) read the same frames, python-can's; so does a container whose header declares
    a size one byte short of its data (not intact in place: that group is read the other way)."""
    import struct

    raw = bytearray(many_containers.read_bytes())
    ref = _python_can(many_containers)
    whole = bytes(raw)
    bodies, _, _ = blf_containers.containers(whole, 144)
    _, body, _, size = bodies[len(bodies) // 3]
    data_at = np.frombuffer(body, np.uint8).ctypes.data - np.frombuffer(whole, np.uint8).ctypes.data
    at = data_at - 16 + 8  # the container header (16 bytes before its data) holds the uncompressed size at 8
    assert struct.unpack_from("<L", raw, at)[0] == size
    short = bytearray(raw)
    struct.pack_into("<L", short, at, size - 1)
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(2) as pool:  # the intact file is read in place
        assert blf_containers.DirectGroup.start(bodies[:8], pool, None).intact()
        cut, _, _ = blf_containers.containers(bytes(short), 144)
        k = len(bodies) // 3
        assert not blf_containers.DirectGroup.start(cut[k - 4:k + 4], pool, None).intact()
    for data in (bytes(raw), bytes(short)):
        _assert_same_frames(concat_frames(list(blf_batches(data, many_containers, group_bytes=group_bytes))), ref)
    monkeypatch.setattr(blf_containers.DirectGroup, "start", classmethod(lambda cls, *a: None))
    _assert_same_frames(concat_frames(list(blf_batches(bytes(short), many_containers, group_bytes=group_bytes))), ref)


def test_truncated_log_in_groups_keeps_its_part_and_warns(many_containers, tmp_path, monkeypatch):
    monkeypatch.setattr(blf_containers, "GROUP_BYTES", 8192)
    raw = many_containers.read_bytes()
    cut = tmp_path / "cut.blf"
    cut.write_bytes(raw[: len(raw) * 2 // 3])
    with pytest.warns(UserWarning, match="header declares .* keeping the"):
        frames = read_frames(cut)
    ref = _python_can(many_containers)
    assert 0.5 * len(ref) < frames.height < 0.7 * len(ref)
    np.testing.assert_array_equal(frames["t_s"].to_numpy(), [m.timestamp for m in ref[: frames.height]])


def test_signals_decoded_batch_by_batch_equal_cantools(monkeypatch):
    monkeypatch.setattr(blf_containers, "GROUP_BYTES", 1)  # a batch per container
    path = SAMPLES / "tire2_v10.blf"
    db = load_dbc(SAMPLES / "rig.dbc")
    assert len(list(iter_frames(path))) > 1
    log = decode_can(iter_frames(path), db, source=str(path))
    ref = cantools.database.load_file(str(SAMPLES / "rig.dbc"))
    want: dict[str, list] = {}
    for m in _python_can(path):
        msg = ref.get_message_by_frame_id(m.arbitration_id)
        want.setdefault(msg.name, []).append(ref.decode_message(m.arbitration_id, m.data, decode_choices=False))
    assert set(log.messages) == set(want)
    for name, rows in want.items():
        table = log.messages[name]
        assert table.height == len(rows)
        for sig in {s for r in rows for s in r}:  # a multiplexed signal is absent (NaN) in the other frames
            np.testing.assert_allclose(table[sig].to_numpy(), [r.get(sig, np.nan) for r in rows], rtol=0, atol=1e-12)


def test_wanted_signals_only_and_unknown_ids_still_counted():
    path = SAMPLES / "tire2_v10.blf"
    db = load_dbc(SAMPLES / "rig.dbc")
    full = decode_can(read_frames(path), db)
    part = decode_can(iter_frames(path), db, wanted={"RingSensor": {"RingSpeed"}}, as_arrays=True)
    assert set(part.messages) == {"RingSensor"} and set(part.messages["RingSensor"]) == {"t_s", "RingSpeed"}
    np.testing.assert_array_equal(part.messages["RingSensor"]["RingSpeed"], full.messages["RingSensor"]["RingSpeed"])
    assert part.present == {k: v.height for k, v in full.messages.items()}


def test_aligned_slices_join_to_the_recordings_frame():
    path = SAMPLES / "tire2_two_events.blf"
    whole = recording.open_recording(path).frame
    table = recording.aligned_slices(path, rows=997)
    parts = list(table.slices)
    joined = pl.concat(parts)
    assert len(parts) == -(-whole.height // 997) and all(p.schema == pl.Schema(table.schema) for p in parts)
    assert table.n_rows == whole.height and joined.shape == whole.shape
    assert joined.equals(whole)


def test_decode_command_writes_tables_that_read_back_as_the_recording_and_the_frames(tmp_path):
    from rigreplay.replay.cli import main

    out = tmp_path / "rec.parquet"
    assert main(["decode", str(SAMPLES / "tire2_two_events.blf"), "-o", str(out)]) == 0
    whole = recording.open_recording(SAMPLES / "tire2_two_events.blf").frame
    assert pl.read_parquet(out).equals(whole)
    frames_csv = tmp_path / "frames.csv"
    assert main(["decode", str(SAMPLES / "tire2_v10.blf"), "--table", "frames", "-o", str(frames_csv)]) == 0
    back = pl.read_csv(frames_csv)
    ref = _python_can(SAMPLES / "tire2_v10.blf")
    assert back.height == len(ref)
    assert back["payload"].cast(pl.Utf8).str.zfill(16).to_list()[:50] == [bytes(m.data).hex() for m in ref[:50]]


def test_prefetch_keeps_order_raises_the_producers_error_and_stops_early():
    import threading

    from rigreplay.decoders.prefetch import prefetch

    assert list(prefetch(iter(range(1000)), depth=3)) == list(range(1000))

    def broken():
        yield 1
        yield 2
        raise ValueError("cut at byte 42")

    got = []
    with pytest.raises(ValueError, match="cut at byte 42"):
        for x in prefetch(broken()):
            got.append(x)
    assert got == [1, 2]
    made = []

    def endless():
        i = 0
        while True:
            made.append(i)
            yield i
            i += 1

    for x in prefetch(endless(), depth=2):
        if x == 5:
            break
    assert len(made) <= 5 + 1 + 2 + 1  # the producer stopped a few items ahead, not run on
    assert not any(t.name == "rigreplay-prefetch" for t in threading.enumerate())


def test_table_sink_raises_what_the_slices_raise_and_leaves_no_file(tmp_path):
    from rigreplay.decoders.errors import CorruptLogError
    from rigreplay.replay.atomic import atomic_path
    from rigreplay.replay.table_sink import write_slices

    def slices():
        yield pl.DataFrame({"t_s": [0.0, 1.0]})
        raise CorruptLogError("x.blf", "breaks off at byte 7")

    out = tmp_path / "t.parquet"
    with pytest.raises(CorruptLogError, match="byte 7"), atomic_path(out) as tmp:
        write_slices(tmp, slices(), {"t_s": pl.Float64})
    assert list(tmp_path.iterdir()) == []
    assert write_slices(out, iter([pl.DataFrame({"t_s": [0.5]})] * 3), {"t_s": pl.Float64}) == 3
    assert pl.read_parquet(out)["t_s"].to_list() == [0.5] * 3


@pytest.mark.parametrize("suffix", [".log", ".asc"])
def test_text_log_in_stretches_gives_python_cans_frames_even_where_a_stretch_is_declined(tmp_path, monkeypatch,
                                                                                        suffix):
    """A candump / ASC log read a stretch of lines at a time: plain data frames first (compiled),
    then stretches with remote, error and FD frames only python-can reads there; together
    they are python-can's frames of the whole file."""
    from can.io.logger import MESSAGE_WRITERS

    from rigreplay.decoders.fast_can import Unparsed, iter_fast, text_stream
    from rigreplay.decoders.formats import format_of

    plain = [m for m in _messages(6000, seed=5) if not (m.is_remote_frame or m.is_error_frame or m.is_fd)]
    msgs = plain + _messages(3000, seed=6)
    path = tmp_path / f"mixed{suffix}"
    with MESSAGE_WRITERS[suffix](str(path)) as w:
        for m in msgs:
            w.on_message_received(m)
    monkeypatch.setattr(text_stream, "CHUNK_BYTES", 20_000)
    parts = list(iter_fast(path, format_of(path)))
    assert len(parts) > 5
    assert not isinstance(parts[0], Unparsed) and any(isinstance(p, Unparsed) for p in parts)
    frames = read_frames(path)
    ref = _python_can(path)
    assert frames.height == len(ref)
    np.testing.assert_array_equal(frames["t_s"].to_numpy(), [m.timestamp for m in ref])
    assert frames["arbitration_id"].to_list() == [m.arbitration_id for m in ref]
    assert frames["is_remote_frame"].to_list() == [m.is_remote_frame for m in ref]
    assert frames["is_error_frame"].to_list() == [m.is_error_frame for m in ref]
    assert frames["payload"].to_list() == [bytes(m.data) for m in ref]
    assert frames["channel"].to_list() == [None if m.channel is None else str(m.channel) for m in ref]


def test_decoding_ahead_in_a_thread_gives_the_same_signals(monkeypatch):
    monkeypatch.setattr(blf_containers, "GROUP_BYTES", 1)
    path = SAMPLES / "tire2_v10.blf"
    db = load_dbc(SAMPLES / "rig.dbc")
    plain = decode_can(iter_frames(path), db, as_arrays=True)
    ahead = decode_can(iter_frames(path), db, as_arrays=True, ahead=True)
    assert plain.present == ahead.present and set(plain.messages) == set(ahead.messages)
    for name, cols in plain.messages.items():
        for col, v in cols.items():
            np.testing.assert_array_equal(ahead.messages[name][col], v)


def test_a_blf_of_its_header_alone_is_a_corrupt_log_after_the_parser_is_loaded(tmp_path):
    """No container: the empty columns come from numpy, not from the cached ``_alloc`` kernel called
    from Python (once a kernel that calls it inside is loaded, numba's boxing of its result failed:
    SystemError). Seen by test_bad_input's mutations."""
    from rigreplay.decoders.errors import CorruptLogError
    from rigreplay.decoders.fast_can.blf_objects import _parse_blf
    from rigreplay.decoders.fast_can.common import _DLC2LEN

    _parse_blf(np.zeros(0, np.uint8), 0.0, _DLC2LEN)  # the parser (and the _alloc inside it) loaded
    log = tmp_path / "header.blf"
    log.write_bytes((SAMPLES / "tire2_v10.blf").read_bytes()[:blf_containers.FILE_HEADER.size])
    with pytest.raises(CorruptLogError, match="no frame could be read"):
        read_frames(log)
