"""MCAP: every conformance file yields the records its .json lists; sample files decode
through mcap's factories (JSON, protobuf, ROS 2), topic filters, files cut short."""
from __future__ import annotations

import json
import warnings

import numpy as np
import pytest

from rigreplay.decoders.can_frames import TruncatedLogWarning, read_frames
from rigreplay.decoders.errors import CorruptLogError
from rigreplay.decoders.mcap_log import McapTopicError, iter_records, read_mcap

from ..conftest import EXTERNAL, SAMPLES

CONFORMANCE = EXTERNAL / "mcap-conformance"


def conformance_files():
    return sorted(CONFORMANCE.rglob("*.mcap")) if CONFORMANCE.exists() else []


def expected(path):
    doc = json.loads(path.with_suffix(".json").read_text())
    fields = [(r["type"], dict(r["fields"])) for r in doc["records"]]
    topics = {int(f["id"]): f["topic"] for t, f in fields if t == "Channel"}
    msgs = [(topics[int(f["channel_id"])], int(f["log_time"]), int(f["publish_time"]), int(f["sequence"]),
             bytes(int(x) for x in f["data"])) for t, f in fields if t == "Message"]
    meta = [(f["name"], f["metadata"]) for t, f in fields if t == "Metadata"]
    return msgs, meta


@pytest.mark.parametrize("path", conformance_files(), ids=lambda p: p.name)
def test_conformance_file_yields_listed_messages_and_metadata(path):
    if path.read_bytes().startswith(b"version https://git-lfs"):  # stored as a pointer: invalid here by design
        with pytest.raises(CorruptLogError, match="Git LFS pointer"):
            list(iter_records(path))
        return
    want_msgs, want_meta = expected(path)
    got_msgs, got_meta = [], []
    for kind, rec in iter_records(path):
        if kind == "message":
            got_msgs.append((rec.topic, rec.log_time_ns, rec.publish_time_ns, rec.sequence, bytes(rec.data)))
        else:
            got_meta.append(rec)
    assert got_msgs == want_msgs
    assert got_meta == want_meta


def conformance_specs():
    """One .json per test case and variant (the .mcap beside it may be a Git LFS pointer here)."""
    return sorted(CONFORMANCE.rglob("*.json")) if CONFORMANCE.exists() else []


def _rebuild(spec, out):
    """Write the records a conformance .json lists with mcap's own Writer, in the variant's layout
    (ch = chunked, mx = message indexes, st = statistics, sum = summary offsets, rch/rsh = repeated
    channels/schemas in the summary)."""
    from mcap.writer import CompressionType, IndexType, Writer

    doc = json.loads(spec.read_text())
    features = set(doc["meta"]["variant"]["features"])
    kw = dict(use_chunking="ch" in features, use_statistics="st" in features,
              use_summary_offsets="sum" in features, repeat_channels="rch" in features,
              repeat_schemas="rsh" in features, compression=CompressionType.NONE,
              index_types=(IndexType.ALL if "mx" in features or "chx" in features else IndexType.NONE))
    with open(out, "wb") as f:
        w = Writer(f, **kw)
        started = False
        for rec in doc["records"]:
            t, fl = rec["type"], dict(rec["fields"])
            if t == "Header":
                w.start(profile=fl["profile"], library=fl["library"])
                started = True
            elif t == "Schema" and started:
                w.register_schema(name=fl["name"], encoding=fl["encoding"], data=bytes(int(x) for x in fl["data"]))
            elif t == "Channel" and started:
                w.register_channel(topic=fl["topic"], message_encoding=fl["message_encoding"],
                                   schema_id=int(fl["schema_id"]), metadata=fl["metadata"])
            elif t == "Message":
                w.add_message(channel_id=int(fl["channel_id"]), log_time=int(fl["log_time"]),
                              publish_time=int(fl["publish_time"]), sequence=int(fl["sequence"]),
                              data=bytes(int(x) for x in fl["data"]))
            elif t == "Metadata":
                w.add_metadata(fl["name"], fl["metadata"])
            elif t == "Attachment":
                w.add_attachment(create_time=int(fl["create_time"]), log_time=int(fl["log_time"]), name=fl["name"],
                                 media_type=fl["media_type"], data=bytes(int(x) for x in fl["data"]))
            elif t in ("DataEnd", "Footer"):
                break
        w.finish()


@pytest.mark.parametrize("spec", conformance_specs(), ids=lambda p: p.stem)
def test_conformance_records_rebuilt_by_mcap_writer_read_back(spec, tmp_path):
    """Where the corpus holds only LFS pointers, its .json still says what each variant contains:
    the same records written by mcap's Writer in the variant's layout must read back exactly."""
    want_msgs, want_meta = expected(spec)
    out = tmp_path / "rebuilt.mcap"
    _rebuild(spec, out)
    got = list(iter_records(out))
    assert [(r.topic, r.log_time_ns, r.publish_time_ns, r.sequence, bytes(r.data))
            for k, r in got if k == "message"] == want_msgs
    assert [r for k, r in got if k == "metadata"] == want_meta


def test_conformance_corpus_is_there_or_skipped():
    if not CONFORMANCE.exists():
        pytest.skip("../shared/external/mcap-conformance absent")
    assert len(conformance_files()) > 100


@pytest.mark.parametrize("name", ["tire2_v10.mcap", "tire2_v10_protobuf.mcap"])
def test_decoded_topics_match_across_encodings(name):
    log = read_mcap(SAMPLES / name)
    ref = read_mcap(SAMPLES / "tire2_v10.mcap")  # JSON, via json.loads: an independent route to protobuf
    assert set(log.topics) == {f"/rig/{s}" for s in ("ring", "wheel", "drum", "load", "brake", "status")}
    for topic, frame in ref.topics.items():
        assert log.topics[topic].equals(frame), topic
    assert log.metadata["rigreplay.test"]["tire"] == "tire2"


def test_topic_filter_reads_only_what_is_asked():
    log = read_mcap(SAMPLES / "tire2_v10_protobuf.mcap", topics=["/rig/drum"])
    assert list(log.topics) == ["/rig/drum"]
    assert log.topics["/rig/drum"].columns == ["t_s", "dyno_speed_mps"]
    with pytest.raises(McapTopicError, match="/rig/nope"):
        read_mcap(SAMPLES / "tire2_v10.mcap", topics=["/rig/nope"])


def test_raw_can_in_mcap_gives_the_blf_frames():
    mcap_frames = read_mcap(SAMPLES / "tire2_v10_rawcan.mcap").can_frames
    blf = read_frames(SAMPLES / "tire2_v10.blf")
    assert mcap_frames.height == blf.height
    for col in ("arbitration_id", "is_extended_id", "dlc", "payload"):
        assert mcap_frames[col].to_list() == blf[col].to_list(), col
    assert (mcap_frames["t_s"] - blf["t_s"]).abs().max() < 1e-6  # ns log times vs BLF's 10 us ticks


def test_mcap_without_summary_reads_the_same(tmp_path):
    """Cut the summary and footer off: the data section alone must still give every message."""
    data = (SAMPLES / "tire2_v10.mcap").read_bytes()
    # DataEnd record opcode 0x0F follows the last message; keep everything before the summary
    cut = tmp_path / "nosummary.mcap"
    full = read_mcap(SAMPLES / "tire2_v10.mcap")
    idx = data.rfind(b"\x0f\x04\x00\x00\x00\x00\x00\x00\x00")  # DataEnd: opcode + length 4
    assert idx > 0
    cut.write_bytes(data[: idx])
    with pytest.warns(TruncatedLogWarning, match="without its footer"):
        got = read_mcap(cut)
    for topic, frame in full.topics.items():
        assert got.topics[topic].equals(frame)


def test_truncated_mcap_keeps_messages_and_warns(tmp_path):
    data = (SAMPLES / "tire2_v10.mcap").read_bytes()
    full = sum(f.height for f in read_mcap(SAMPLES / "tire2_v10.mcap").topics.values())
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])  # inside the message indexes after the (one) chunk
    with pytest.warns(TruncatedLogWarning, match=r"keeping the \d+ messages read \(the last at t = "):
        log = read_mcap(cut)
    assert sum(f.height for f in log.topics.values()) == full
    cut.write_bytes(data[: len(data) // 5])  # inside the compressed chunk: its readable records are kept
    with pytest.warns(TruncatedLogWarning, match="cut by the end of the file"):
        log = read_mcap(cut)
    n = sum(f.height for f in log.topics.values())
    assert 0.05 * full < n < full  # the messages before the cut, in order, none invented
    t = log.topics["/rig/ring"]["t_s"]
    assert t.is_sorted() and t[-1] < read_mcap(SAMPLES / "tire2_v10.mcap").topics["/rig/ring"]["t_s"][-1]
    cut.write_bytes(data[:100])  # inside the first record: nothing is readable
    with pytest.raises(CorruptLogError, match="cut.mcap"):
        read_mcap(cut)


@pytest.mark.parametrize("content", [b"", b"not an mcap file at all" * 20])
def test_not_mcap_is_a_clear_error(tmp_path, content):
    f = tmp_path / "bad.mcap"
    f.write_bytes(content)
    with pytest.raises(CorruptLogError) as info, warnings.catch_warnings():
        warnings.simplefilter("error")
        read_mcap(f)
    assert str(f) in str(info.value)


def test_recording_decodes_only_the_mapped_topics(tmp_path, monkeypatch):
    """A map naming no status topic: the 67 /rig/status messages are never decoded."""
    import rigreplay.decoders.mcap_log as ml
    from rigreplay.decoders.recording import open_recording

    roles = (("dyno_speed_mps", "drum", "dyno_speed_mps", "m/s"), ("wheel_speed_radps", "wheel", "wheel_speed_radps", "rad/s"),
             ("ring_speed_radps", "ring", "ring_speed_radps", "rad/s"), ("normal_load_n", "load", "normal_load_n", "N"),
             ("brake_torque_nm", "brake", "brake_torque_nm", "Nm"), ("brake_pressure_pa", "brake", "brake_pressure_bar", "bar"),
             ("ring_twist_rad", "ring", "ring_twist_rad", "rad"), ("test_phase", "ring", "ring_speed_radps", ""))
    m = tmp_path / "map.toml"
    m.write_text("".join(f'[roles.{r}]\nsources = [{{ topic = "/rig/{t}", field = "{f}", unit = "{u}" }}]\n'
                         for r, t, f, u in roles))
    full = read_mcap(SAMPLES / "tire2_v10.mcap")
    mapped = sum(full.topics[f"/rig/{t}"].height for t in ("drum", "wheel", "ring", "load", "brake"))
    decoded = []  # JSON topics are parsed a channel at a time (_json_frame): count the documents it gets
    real = ml._json_frame
    monkeypatch.setattr(ml, "_json_frame", lambda t_ns, docs, topic, bad: (decoded.extend(docs),
                                                                           real(t_ns, docs, topic, bad))[1])
    rec = open_recording(SAMPLES / "tire2_v10.mcap", channels=m)
    assert len(decoded) == mapped < mapped + full.topics["/rig/status"].height
    assert rec.frame.height > 6000


def test_json_a_channel_at_a_time_equals_per_message_json_loads(monkeypatch):
    """polars' one-call NDJSON parse gives the frames json.loads per message gives (the fallback)."""
    import polars as pl

    import rigreplay.decoders.mcap_log as ml

    fast = read_mcap(SAMPLES / "tire2_v10.mcap")

    def refuse(*_a, **_k):
        raise pl.exceptions.ComputeError("forced")

    monkeypatch.setattr(ml.pl, "read_ndjson", refuse)
    slow = read_mcap(SAMPLES / "tire2_v10.mcap")
    assert set(fast.topics) == set(slow.topics)
    for t in fast.topics:
        a, b = fast.topics[t], slow.topics[t]
        assert sorted(a.columns) == sorted(b.columns), t
        for c in a.columns:
            x, y = a[c], b[c]
            if x.dtype.is_numeric():
                np.testing.assert_allclose(x.cast(pl.Float64).to_numpy(), y.cast(pl.Float64).to_numpy(), rtol=0, atol=0)
            else:
                assert x.to_list() == y.to_list(), (t, c)
