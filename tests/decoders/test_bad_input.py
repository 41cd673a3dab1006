"""Property tests: mutated sample logs (cut, bytes flipped, zeroed) give frames, a warning, or
one of the project's own errors — never another exception, never a hang."""
from __future__ import annotations

import functools
import os
import pathlib
import time
import warnings

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rigreplay.decoders.errors import DecodeError
from rigreplay.decoders.recording import open_recording

from ..conftest import SAMPLES

LOGS = ["tire2_v10.blf", "tire1_v10.asc", "tire1_v10.log", "tire2_v10.mcap", "tire2_v10_protobuf.mcap",
        "tire2_v10_rawcan.mcap", "tire1_v10.csv", "tire1_v10.trc"]
TIME_LIMIT_S = float(os.environ.get("RIGREPLAY_FUZZ_TIME_LIMIT_S", "20"))  # (the bounds-checked run compiles as it goes)


@functools.lru_cache(maxsize=None)
def source_bytes(name: str) -> bytes:
    """A sample log's bytes; the CSV and TRC twins of tire1_v10.log written once with python-can."""
    path = SAMPLES / name
    if path.exists():
        return path.read_bytes()
    import tempfile

    import can

    out = pathlib.Path(tempfile.mkdtemp()) / name
    with can.Logger(str(out)) as w:
        for m in can.LogReader(str(SAMPLES / "tire1_v10.log")):
            w.on_message_received(m)
    return out.read_bytes()


@st.composite
def mutations(draw):
    name = draw(st.sampled_from(LOGS))
    data = bytearray(source_bytes(name))
    kind = draw(st.sampled_from(["cut", "flip", "zero", "both"]))
    if kind in ("cut", "both"):
        data = data[: draw(st.integers(0, len(data)))]
    if kind in ("flip", "both") and data:
        for _ in range(draw(st.integers(1, 20))):
            i = draw(st.integers(0, len(data) - 1))
            data[i] ^= 1 << draw(st.integers(0, 7))
    if kind == "zero" and data:
        i = draw(st.integers(0, len(data) - 1))
        data[i: i + draw(st.integers(1, 4096))] = bytes(min(4096, len(data) - i))
    return name, bytes(data)


@settings(max_examples=int(__import__("os").environ.get("RIGREPLAY_FUZZ_EXAMPLES", 60)), deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture,
                                                                  HealthCheck.too_slow])
@pytest.mark.slow
@given(m=mutations())
def test_mutated_logs_raise_only_project_errors(tmp_path_factory, m):
    name, data = m
    d = tmp_path_factory.mktemp("mut")
    f = d / name
    f.write_bytes(data)
    (d / "rig.dbc").write_bytes((SAMPLES / "rig.dbc").read_bytes())
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            rec = open_recording(f)
        except DecodeError as exc:
            assert exc.source == str(f) and str(exc).startswith(f"{f}: ")  # names the broken log
        else:
            assert rec.frame.height > 0
    assert time.perf_counter() - t0 < TIME_LIMIT_S


@pytest.fixture(scope="module")
def plain_blf(tmp_path_factory):
    """A BLF with uncompressed containers (python-can's writer, compression_level=0): mutations
    land in the object stream itself, where the compiled parser reads sizes and offsets."""
    import can

    path = tmp_path_factory.mktemp("plain") / "plain.blf"
    msgs = list(can.LogReader(str(SAMPLES / "tire2_v10.blf")))[:3000]
    with can.BLFWriter(str(path), compression_level=0) as w:
        for m in msgs:
            w.on_message_received(m)
    return path.read_bytes()


@settings(max_examples=int(__import__("os").environ.get("RIGREPLAY_FUZZ_EXAMPLES", 60)), deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(data=st.data())
def test_compiled_blf_parser_survives_mutated_object_streams(plain_blf, tmp_path_factory, data):
    from rigreplay.decoders.can_frames import read_frames

    raw = bytearray(plain_blf)
    for _ in range(data.draw(st.integers(1, 40))):
        i = data.draw(st.integers(144, len(raw) - 1))  # past the file header: inside objects
        raw[i] = data.draw(st.integers(0, 255))
    f = tmp_path_factory.mktemp("mut") / "m.blf"
    f.write_bytes(bytes(raw))
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            frames = read_frames(f)
        except DecodeError:
            return
    assert frames.height <= 3000 * 2 and time.perf_counter() - t0 < TIME_LIMIT_S
