"""The test session's shared work: ``analyze`` of the same recording with the same parameters and
options, and a batch's figures of the same table, computed once per test process — as a session
fixture would, but for every route the tests take to them (the CLI's commands run in-process,
batches, the report, the fixtures).

Why: the suite analyses the sample logs ~130 times, ~80 of them distinct (~0.4 s each), and
draws a batch's figures ~20 times (~1 s each) for few distinct tables.

What makes two calls the same (the key):
- ``analyze``: everything it reads — the recording's path, frame and per-role series (their
  contents, hashed), sources, metadata, start time, gaps, dropped samples, inputs, channels,
  spans and notes — and the tire, rig and options (frozen dataclasses, compared by value). A hit
  gives the caller's own recording and fresh lists, so nothing a caller changes reaches the next.
- ``batch_images``: the batch table (every column, as its CSV text) and ``svg``; the curves and
  planes are drawn from that table. A hit gives a fresh list of the (frozen) images.
Both are deterministic, so a hit is what the call would compute.

Off (every call computed, none kept) for a test marked ``fresh_analysis``, and in a test from the
moment it patches an attribute, an item or the environment with ``monkeypatch`` (what it patches
may be what an analysis runs, which no key can see; ``chdir`` alone keeps it on).
"""
from __future__ import annotations

import dataclasses
import hashlib
import sys

_MEMO: dict[tuple[str, str], object] = {}
_ON = {"value": True}


def enable(on: bool) -> None:
    _ON["value"] = on


def _frame_digest(h, frame) -> None:
    h.update(repr((frame.columns, [str(d) for d in frame.dtypes], frame.height)).encode())
    if frame.height:
        h.update(frame.hash_rows(seed=0).to_numpy().tobytes())


def analysis_key(rec, tire, rig, opt=None) -> str:  # (None: the default options)
    h = hashlib.blake2b(digest_size=20)
    _frame_digest(h, rec.frame)
    for role in sorted(rec.series):
        h.update(role.encode())
        _frame_digest(h, rec.series[role])
    gaps = {r: g.tobytes() for r, g in sorted(rec.gaps.items())}
    spans = None if rec.spans is None else rec.spans.tobytes()
    h.update(repr((rec.path, rec.sources, rec.metadata, rec.start_epoch_s, gaps, rec.dropped, rec.inputs,
                   rec.notes, rec.channels, spans, rec.log_duration_s, tire, rig, opt)).encode())
    return h.hexdigest()


def _fresh_analysis(got, rec, *_):
    return dataclasses.replace(got, recording=rec, events=list(got.events), notes=list(got.notes),
                               warnings=list(rec.notes))


def _images_key(frame, curves, planes, *, svg: bool = False) -> str:
    return hashlib.blake2b((frame.write_csv() + f"|svg={svg}").encode(), digest_size=20).hexdigest()


# module, function, key of its arguments, what a hit returns (from the kept result and the arguments)
SHARED = (
    ("rigreplay.replay.analysis.analyze", "analyze", analysis_key, _fresh_analysis),
    ("rigreplay.replay.report.html", "batch_images", _images_key, lambda got, *a, **k: list(got)),
)


def _shared(name, real, key, fresh):
    def call(*args, **kwargs):
        if not _ON["value"]:
            return real(*args, **kwargs)
        k = (name, key(*args, **kwargs))
        if k not in _MEMO:
            _MEMO[k] = real(*args, **kwargs)
        return fresh(_MEMO[k], *args, **kwargs)

    call.__doc__, call.__wrapped__ = real.__doc__, real
    return call


def off_when_patched() -> None:
    """``monkeypatch``'s patching methods turn the shared work off for the rest of the test."""
    import pytest

    for name in ("setattr", "delattr", "setitem", "delitem", "setenv", "delenv"):
        real = getattr(pytest.MonkeyPatch, name)

        def patched(self, *args, _real=real, **kwargs):
            enable(False)
            return _real(self, *args, **kwargs)

        setattr(pytest.MonkeyPatch, name, patched)


def install() -> None:
    """Put the shared work in front of each function wherever a loaded rigreplay module holds it."""
    import importlib

    off_when_patched()

    for module, fn, key, fresh in SHARED:
        real = getattr(importlib.import_module(module), fn)
        shared = _shared(fn, real, key, fresh)
        for name, m in list(sys.modules.items()):
            if name.startswith("rigreplay") and m is not None:
                for attr, value in list(vars(m).items()):
                    if value is real:
                        setattr(m, attr, shared)
