"""Flat protobuf MCAP channels parsed as arrays: what mcap's protobuf decoder gives, every scalar type."""
from __future__ import annotations


import numpy as np
import pytest

import rigreplay.decoders.mcap_log as mcap_log
from rigreplay.decoders.mcap_protobuf_flat import flat_layout

from ..conftest import SAMPLES

T = {"double": 1, "float": 2, "int64": 3, "int32": 5, "bool": 8, "uint32": 13, "enum": 14, "sfixed32": 15,
     "sfixed64": 16, "sint32": 17, "sint64": 18, "fixed32": 7, "string": 9}


def _classes():
    """t.Flat (every supported scalar type) and t.Wide (the same + fields Flat does not know)."""
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

    fdp = descriptor_pb2.FileDescriptorProto(name="t/flat.proto", package="t", syntax="proto3")
    enum = fdp.enum_type.add(name="Phase")
    for i, n in enumerate(("IDLE", "BRAKE", "LOCKED")):
        enum.value.add(name=n, number=i)
    for msg_name, extra in (("Flat", False), ("Wide", True)):
        m = fdp.message_type.add(name=msg_name)
        for k, (name, typ) in enumerate(list(T.items())[:-1], start=1):
            f = m.field.add(name=f"f_{name}", number=k, type=typ, label=1)
            if name == "enum":
                f.type_name = ".t.Phase"
        if extra:
            m.field.add(name="note", number=40, type=T["string"], label=1)
            m.field.add(name="more", number=41, type=T["double"], label=1)
    pool = descriptor_pool.DescriptorPool()
    pool.Add(fdp)
    fds = descriptor_pb2.FileDescriptorSet(file=[fdp]).SerializeToString()
    return (message_factory.GetMessageClass(pool.FindMessageTypeByName("t.Flat")),
            message_factory.GetMessageClass(pool.FindMessageTypeByName("t.Wide")), fds)


@pytest.fixture
def flat_mcap(tmp_path):
    from mcap.writer import Writer

    _, wide, fds = _classes()
    rng = np.random.default_rng(11)
    path = tmp_path / "flat.mcap"
    with open(path, "wb") as f:
        w = Writer(f, chunk_size=2048)
        w.start()
        sid = w.register_schema(name="t.Flat", encoding="protobuf", data=fds)
        cid = w.register_channel(topic="/flat", message_encoding="protobuf", schema_id=sid)
        for i in range(2000):
            vals = {"f_double": float(rng.normal()), "f_float": float(np.float32(rng.normal())),
                    "f_int64": int(rng.integers(-2**62, 2**62)), "f_int32": int(rng.integers(-2**31, 2**31)),
                    "f_bool": bool(i % 3), "f_uint32": int(rng.integers(0, 2**32)), "f_enum": i % 3,
                    "f_sfixed32": int(rng.integers(-2**31, 2**31)), "f_sfixed64": int(rng.integers(-2**62, 2**62)),
                    "f_sint32": int(rng.integers(-2**31, 2**31)), "f_sint64": int(rng.integers(-2**62, 2**62)),
                    "f_fixed32": int(rng.integers(0, 2**32)), "note": "x" * (i % 5), "more": 1.5}
            if i % 7 == 0:  # some fields absent: they read as 0
                for k in ("f_double", "f_int32", "f_sint64", "f_bool"):
                    vals.pop(k)
            data = wide(**vals).SerializeToString()
            if i % 13 == 0:  # the same field twice: the last wins
                data += wide(f_double=-7.25).SerializeToString()
            ns = 1_700_000_000_000_000_000 + i * 1_000_000
            w.add_message(channel_id=cid, log_time=ns, publish_time=ns, data=data)
        w.finish()
    return path


def test_flat_protobuf_as_arrays_equals_mcaps_decoder(flat_mcap, monkeypatch):
    import rigreplay.decoders.mcap_protobuf_flat as flat

    parsed = []
    real = flat.flat_table
    monkeypatch.setattr(flat, "flat_table", lambda *a: parsed.append(1) or real(*a))
    for path in (flat_mcap, SAMPLES / "tire2_v10_protobuf.mcap"):
        ours = mcap_log.read_mcap(path).topics
        with monkeypatch.context() as m:
            m.setattr(mcap_log, "_flat_arrays", lambda item, layouts, out: False)  # mcap's decoder, one by one
            ref = mcap_log.read_mcap(path).topics
        assert sorted(ours) == sorted(ref)
        for topic, frame in ref.items():
            assert ours[topic].schema == frame.schema, topic
            assert ours[topic].equals(frame), topic
        if path == flat_mcap:
            got = ours["/flat"]
            assert got.height == 2000 and (got["f_double"] == -7.25).sum() == -(-2000 // 13)  # the last one wins
            assert (got["f_int32"] < 0).any() and (got["f_sint64"] < 0).any() and not got["f_bool"][0]
            assert "note" not in got.columns  # a field the schema does not know
    assert len(parsed) > 10  # the batches went through the array parse


def test_a_message_with_a_string_or_repeated_field_is_not_flat():
    from google.protobuf import descriptor_pb2

    fdp = descriptor_pb2.FileDescriptorProto(name="x.proto", package="x", syntax="proto3")
    m = fdp.message_type.add(name="M")
    m.field.add(name="a", number=1, type=T["double"], label=1)

    class Schema:
        encoding, name = "protobuf", "x.M"
        data = descriptor_pb2.FileDescriptorSet(file=[fdp]).SerializeToString()

    assert flat_layout(Schema()) == (["a"], [1], [T["double"]])
    m.field.add(name="s", number=2, type=T["string"], label=1)
    Schema.data = descriptor_pb2.FileDescriptorSet(file=[fdp]).SerializeToString()
    assert flat_layout(Schema()) is None
    m.field.pop()
    m.field.add(name="r", number=2, type=T["double"], label=3)  # repeated
    Schema.data = descriptor_pb2.FileDescriptorSet(file=[fdp]).SerializeToString()
    assert flat_layout(Schema()) is None
