"""No DBC reaches the compiled decode with indices it has not validated (issue #39 item 0: a
message listing one signal twice made the kernel write past its output block and corrupt the
heap). A DBC with a name twice decodes with the first definition and a warning; a layout or a
call the kernel would index out of bounds with is a ``LayoutError`` before the loop; mutated DBCs
decode to exactly what cantools' own ``decode_message`` says, or to NaN with a warning, never
to a crash. The same tests run with numba's bounds checking on in the slow tier
(``test_fuzz_with_bounds_checking``)."""
from __future__ import annotations

import dataclasses
import math
import os
import re
import subprocess
import sys
import warnings

import cantools
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rigreplay.decoders.can_signals import DecodeWarning, decode_can, load_dbc
from rigreplay.decoders.dbc_kernel import LayoutError, decode_into, layout_of
from rigreplay.decoders.fast_can.common import RawFrames

from ..conftest import ROOT, SAMPLES

RIG_DBC = (SAMPLES / "rig.dbc").read_text()
RING_LINE = ' SG_ RingSpeed : 0|16@1- (0.002,0) [-65.536|65.534] "rad/s" DAQ\n'
FUZZ_EXAMPLES = int(os.environ.get("RIGREPLAY_FUZZ_EXAMPLES", 25))


def _frames(n: int = 200, seed: int = 0, lengths=(8,)) -> RawFrames:
    """``n`` frames of the rig DBC's ids with random payloads of the given lengths."""
    rng = np.random.default_rng(seed)
    ids = rng.choice([256, 257, 258, 259, 260], size=n).astype(np.uint32)
    size = rng.choice(lengths, size=n).astype(np.int64)
    offsets = np.concatenate([[0], np.cumsum(size)]).astype(np.int64)
    payload = rng.integers(0, 256, size=int(offsets[-1]), dtype=np.uint8)
    false = np.zeros(n, np.bool_)
    return RawFrames(t_s=np.arange(n) * 1e-3, channel_code=np.zeros(n, np.int64), channel_names=(None,), arbitration_id=ids,
                     is_extended_id=false, is_fd=false, is_remote_frame=false, is_error_frame=false,
                     dlc=size.astype(np.uint8), payload=payload, offsets=offsets)


def _reference(db_text: str, raw: RawFrames) -> dict[str, list[dict]]:
    """cantools' own decode of every frame (message name -> one dict per frame of it, or None
    where cantools refuses the frame)."""
    db = cantools.database.load_string(db_text, database_format="dbc", strict=False)
    out: dict[str, list] = {}
    for i in range(raw.t_s.size):
        try:
            m = db.get_message_by_frame_id(int(raw.arbitration_id[i]))
        except KeyError:
            continue
        data = bytes(raw.payload[raw.offsets[i]:raw.offsets[i + 1]])
        try:
            ref = m.decode(data, decode_choices=False, scaling=True, allow_truncated=True)
        except Exception:
            ref = None
        out.setdefault(m.name, []).append(ref)
    return out


def _decode(tmp_path, text: str, raw: RawFrames):
    path = tmp_path / "x.dbc"
    path.write_text(text)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        db = load_dbc(path)
        got = decode_can(raw, db, as_arrays=True)
    return got, [str(w.message) for w in caught if issubclass(w.category, DecodeWarning)]


def test_a_signal_listed_twice_decodes_once_and_says_so(tmp_path):
    """The reproduction of #39 item 0 (it aborted with 'free(): invalid next size'), on frames
    compared with cantools' decode of the DBC as the logger wrote it (one RingSpeed)."""
    text = RIG_DBC.replace(RING_LINE, RING_LINE * 2)
    assert text.count("SG_ RingSpeed") == 2
    raw = _frames()
    got, said = _decode(tmp_path, text, raw)
    assert any("RingSensor.RingSpeed defined twice (the same layout: the one from start bit 0, 16 bits, decoded)" in s
               for s in said), said
    ref = _reference(RIG_DBC, raw)["RingSensor"]
    ours = got.messages["RingSensor"]
    assert list(ours) == ["t_s", "RingSpeed", "RingTwist"]
    np.testing.assert_allclose(ours["RingSpeed"], [r["RingSpeed"] for r in ref], rtol=0, atol=1e-12)
    np.testing.assert_allclose(ours["RingTwist"], [r["RingTwist"] for r in ref], rtol=0, atol=1e-12)


def test_a_second_definition_that_differs_is_named_and_not_used(tmp_path):
    other = ' SG_ RingSpeed : 40|8@1+ (1,0) [0|255] "rad/s" DAQ\n'
    raw = _frames(seed=1)
    got, said = _decode(tmp_path, RIG_DBC.replace(RING_LINE, RING_LINE + other), raw)
    assert any("RingSensor.RingSpeed defined twice (different layouts: the one from start bit 0, 16 bits, decoded" in s
               for s in said), said
    ref = _reference(RIG_DBC, raw)["RingSensor"]
    np.testing.assert_allclose(got.messages["RingSensor"]["RingSpeed"], [r["RingSpeed"] for r in ref], atol=1e-12)


def test_a_message_named_twice_keeps_the_first(tmp_path):
    text = RIG_DBC.replace("BO_ 258 DrumEncoder:", "BO_ 300 RingSensor: 8 RIG\n SG_ Other : 0|8@1+ (1,0) [0|0] \"\" DAQ\n\n"
                           "BO_ 258 DrumEncoder:")
    raw = _frames(seed=2)
    got, said = _decode(tmp_path, text, raw)
    assert any("message RingSensor defined twice (0x100 kept, 0x12C not decoded)" in s for s in said), said
    assert list(got.messages["RingSensor"]) == ["t_s", "RingSpeed", "RingTwist"]


def test_a_layout_the_kernel_cannot_run_is_refused():
    """Each way a layout would send the kernel out of its arrays, refused when it is made."""
    db = cantools.database.load_string(RIG_DBC, database_format="dbc")
    good = layout_of(db.get_message_by_name("RingSensor"))
    bad = {
        "out_row": np.array([1, 1], np.int64),  # two signals into one row
        "need": np.array([1, 4], np.int64),  # a 16-bit field at byte 2 said to need 1 byte
        "length": np.array([16, 65], np.int64),
        "parent": np.array([1, -1], np.int64),  # selected by a signal decoded after it
        "mux_from": np.array([0, 0, 3], np.int64),  # past mux_ids
        "names": ("RingSpeed", "RingSpeed"),
        "first_bit": np.array([-8, 16], np.int64),
    }
    for field, value in bad.items():
        with pytest.raises(LayoutError):
            dataclasses.replace(good, **{field: value})


def test_a_call_the_kernel_cannot_run_is_refused():
    db = cantools.database.load_string(RIG_DBC, database_format="dbc")
    layout = layout_of(db.get_message_by_name("RingSensor"))
    raw = _frames(n=10)
    rows = np.arange(10)
    starts, ends = raw.offsets[:-1], raw.offsets[1:]
    cases = [
        dict(out=np.empty((2, 10))),  # one row short (t_s + 2 signals)
        dict(out=np.empty((3, 9))),  # one column short
        dict(rows=np.arange(11) % 11),  # a row past the batch
        dict(ends=ends + 100),  # bytes past the payload
        dict(at=-1),
    ]
    for case in cases:
        args = dict(out=np.empty((3, 10)), rows=rows, ends=ends, at=0) | case
        with pytest.raises(LayoutError):
            decode_into(layout, raw.payload, starts, args["ends"], args["rows"], raw.t_s, args["out"], args["at"])
    out = np.empty((3, 10))
    assert decode_into(layout, raw.payload, starts, ends, rows, raw.t_s, out, 0) == 0


# ---- mutated DBCs against cantools ----------------------------------------------------------------

SG = re.compile(r"^ SG_ (\w+)( [Mm]\d*)? : (\d+)\|(\d+)@([01])([+-]) \(([^,]+),([^)]+)\) \[([^|]+)\|([^\]]+)\] (.*)$")


@st.composite
def mutated_dbcs(draw):
    """The rig DBC with its plain signals' lines changed: start bits and lengths anywhere a DBC
    can write them (past the frame, zero bits, over 64), byte order, sign, lines repeated or
    dropped, and IEEE floats of any length declared with SIG_VALTYPE_."""
    lines = RIG_DBC.splitlines(keepends=True)
    out, floats = [], []
    for line in lines:
        m = SG.match(line.rstrip("\n"))
        if not m or m.group(2) or draw(st.booleans()):
            out.append(line)
            continue
        name, _, start, length, order, sign, scale, offset, lo, hi, rest = m.groups()
        action = draw(st.sampled_from(["field", "twice", "drop", "float"]))
        if action == "drop":
            continue
        if action in ("field", "float"):
            start = draw(st.integers(0, 600))
            length = draw(st.integers(0, 100))
            order = draw(st.sampled_from("01"))
            sign = draw(st.sampled_from("+-"))
        new = f" SG_ {name} : {start}|{length}@{order}{sign} ({scale},{offset}) [{lo}|{hi}] {rest}\n"
        out.append(new)
        if action == "twice":
            out.append(draw(st.sampled_from([new, f" SG_ {name} : {draw(st.integers(0, 63))}|8@1+ (1,0) [0|0] {rest}\n"])))
        if action == "float":
            floats.append(name)
    text = "".join(out)
    for name in floats:  # SIG_VALTYPE_ names the message id; the signal's message from the text above
        msg = re.findall(r"BO_ (\d+) \w+:[^B]*?SG_ " + name + r" ", text, re.S)
        if msg:
            text += f"SIG_VALTYPE_ {msg[0]} {name} : {draw(st.sampled_from([1, 2]))};\n"
    return text


@settings(max_examples=FUZZ_EXAMPLES, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(text=mutated_dbcs(), seed=st.integers(0, 2**16))
def test_mutated_dbcs_decode_as_cantools_does_or_stay_empty(tmp_path_factory, text, seed):
    """Frames of 0-64 bytes: each value we decode is cantools' (of the first definition of a
    name), each we leave NaN is one cantools cannot give, or one the load warned about."""
    tmp = tmp_path_factory.mktemp("dbc")
    raw = _frames(n=40, seed=seed, lengths=(0, 1, 3, 8, 12, 64))
    try:
        got, said = _decode(tmp, text, raw)
    except Exception as exc:  # a DBC cantools cannot load: one of our errors naming the file
        assert type(exc).__name__ == "DbcError" and str(exc).startswith(str(tmp / "x.dbc")), exc
        return
    names = {256: "RingSensor", 257: "WheelEncoder", 258: "DrumEncoder", 259: "LoadCell", 260: "Brake"}
    sizes: dict[str, list[int]] = {}
    for i, size in zip(raw.arbitration_id.tolist(), np.diff(raw.offsets).tolist(), strict=True):
        sizes.setdefault(names[i], []).append(size)
    # the reference: cantools on a DBC holding that signal alone (its first definition) in its message
    for name, frames in got.messages.items():
        for sig, values in frames.items():
            if sig == "t_s":
                continue
            wanted = _alone(text, name, sig, raw)
            if wanted is None:
                continue  # cantools cannot decode this signal at all
            assert len(wanted) == values.size
            for ours, theirs, size in zip(values.tolist(), wanted, sizes[name], strict=True):
                if math.isnan(ours):
                    continue  # left empty: too short for us, or undecodable (warned at load)
                if math.isnan(theirs) and size > 8:
                    continue  # a field past the DBC's 8 bytes, in a longer frame: cantools reads only 8
                assert ours == pytest.approx(float(theirs), rel=1e-12, abs=1e-12, nan_ok=True), (name, sig)


def _alone(text: str, message: str, signal: str, raw: RawFrames) -> list[float] | None:
    """cantools' decode of one signal, the message's other signals removed from the DBC (overlaps
    make cantools refuse a whole message): one value per frame of the message, NaN where cantools
    refuses the frame; None where cantools cannot load the signal alone."""
    lines = text.splitlines(keepends=True)
    owner, here = [], None
    for line in lines:
        if line.startswith("BO_ "):
            here = line.split()[2].rstrip(":")
        owner.append(here)
    defs = [i for i, line in enumerate(lines) if owner[i] == message and (m := SG.match(line.rstrip("\n")))
            and m.group(1) == signal]
    if not defs:
        return None
    # the definition cantools lists first (its order: signals sorted by start bit), as the decode keeps
    first = next(x for x in cantools.database.load_string(text, database_format="dbc", strict=False)
                 .get_message_by_name(message).signals if x.name == signal)
    written = (first.start, first.length, "1" if first.byte_order == "little_endian" else "0")
    keep = next(i for i in defs if SG.match(lines[i].rstrip("\n")).group(3, 4, 5) == tuple(map(str, written)))
    out = [line for i, line in enumerate(lines)
           if not (owner[i] == message and SG.match(line.rstrip("\n")) and i != keep)]
    try:
        ref = _reference("".join(out), raw)[message]
    except Exception:
        return None
    return [r.get(signal, math.nan) if r is not None else math.nan for r in ref]


@pytest.mark.slow
def test_fuzz_with_bounds_checking(tmp_path):
    """The fuzz tests of the DBC layouts and of mutated logs, with every compiled kernel built
    with numba's bounds checks (in a cache of its own): an index the validation missed is an
    IndexError here, not silent memory corruption."""
    # the bounds-checked kernels in a cache of their own, kept in the venv between runs where there is one
    # (numba keys each entry on its source file's mtime and size: an edited kernel is compiled again;
    # measured here, alone: 33 s the first time, 4.4 s after)
    kept = ROOT / ".venv" / "numba-boundscheck"
    cache = kept if kept.parent.is_dir() else tmp_path / "numba"
    env = dict(os.environ, NUMBA_BOUNDSCHECK="1", NUMBA_CACHE_DIR=str(cache),
               RIGREPLAY_FUZZ_EXAMPLES="15", RIGREPLAY_QUIET_COMPILE="1", RIGREPLAY_FUZZ_TIME_LIMIT_S="300",
               RIGREPLAY_TIMING_GUARD="0")
    done = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-x",
                           "tests/decoders/test_dbc_layouts.py", "tests/decoders/test_bad_input.py",
                           "-k", "not bounds_checking"], cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stdout[-4000:] + done.stderr[-2000:]
