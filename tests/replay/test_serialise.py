"""The one JSON writer (``serialise.dumps``) and its inverse (``typed``): what any command's JSON
holds comes back as the standard library's parser reads it — NaN as null at any depth, numpy
scalars and arrays as numbers and lists, enums as their values, a file name's undecodable bytes
(Python's lone surrogates) escaped instead of an encoding error; and ``typed`` rebuilds the
dataclass ``plain`` wrote."""
from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass

import numpy as np
import pytest

from rigreplay.replay.analysis.result import Status
from rigreplay.replay.serialise import dumps, plain, typed


@dataclass(frozen=True)
class _Inner:
    value: float
    tags: tuple[str, ...]


@dataclass(frozen=True)
class _Outer:
    name: str
    inner: _Inner
    status: Status
    per_channel: dict[str, float]
    pair: tuple[float, float] | None


def test_nan_numpy_enums_and_dicts_are_plain_json_at_any_depth():
    doc = {"a": [1.0, float("nan"), [np.float64("inf"), np.int64(3)]], "b": np.array([0.5, np.nan]),
           "s": Status.MEASURED, "nested": {"x": (np.float32(2.5), None)}}
    back = json.loads(dumps(doc))  # strict: dumps refuses NaN (allow_nan=False) unless plain took it out
    assert back == {"a": [1.0, None, [None, 3]], "b": [0.5, None], "s": Status.MEASURED.value,
                    "nested": {"x": [2.5, None]}}


def test_an_undecodable_file_name_is_escaped_not_an_encoding_error(tmp_path):
    name = os.fsdecode(b"run-\xff\xfe.blf")  # Python keeps the bytes as lone surrogates
    text = dumps({"file": name})
    (tmp_path / "out.json").write_text(text, encoding="utf-8")  # what would fail with the raw characters
    assert json.loads((tmp_path / "out.json").read_text(encoding="utf-8"))["file"] == name
    with pytest.raises(UnicodeEncodeError):
        dumps({"file": name}, ascii_only=False).encode("utf-8")


def test_typed_rebuilds_what_plain_wrote():
    obj = _Outer("tire2", _Inner(float("nan"), ("ring", "hub")), Status.BELOW, {"ring_speed_radps": 0.02}, (1.0, 2.0))
    back = typed(_Outer, json.loads(dumps(obj)))
    assert back.name == "tire2" and back.status is Status.BELOW and back.inner.tags == ("ring", "hub")
    assert math.isnan(back.inner.value) and back.pair == (1.0, 2.0) and back.per_channel == {"ring_speed_radps": 0.02}
    assert plain(back) == plain(obj)
