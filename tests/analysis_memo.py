"""The test session's shared analyses: ``analyze`` of the same recording with the same parameters
and options computed once per test process, as a session fixture would, but for every route
the tests take to it (the CLI's commands run in-process, batches, the report, the fixtures).

Why: the suite analyses the sample logs ~130 times, ~80 of them distinct; each takes ~0.4 s.

What makes two calls the same (the key): everything ``analyze`` reads — the recording's
path, frame and per-role series (their contents, hashed), sources, metadata, start time, gaps,
dropped samples, channels, spans and notes — and the tire, rig and options (frozen dataclasses,
compared by value). The analysis is deterministic, so a hit is what the call would compute.
A hit gives the caller's own recording and fresh lists, so nothing a caller changes reaches the next.

Off (every call computed) for a test that uses ``monkeypatch`` (it may patch what an analysis
runs, which the key cannot see) or is marked ``fresh_analysis``.
"""
from __future__ import annotations

import dataclasses
import hashlib
import sys

_MEMO: dict[str, object] = {}
_ON = {"value": True}


def enable(on: bool) -> None:
    _ON["value"] = on


def _frame_digest(h, frame) -> None:
    h.update(repr((frame.columns, [str(d) for d in frame.dtypes], frame.height)).encode())
    if frame.height:
        h.update(frame.hash_rows(seed=0).to_numpy().tobytes())


def key(rec, tire, rig, opt) -> str:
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


def install() -> None:
    """Put the memo in front of ``analyze`` wherever a loaded rigreplay module holds it."""
    import rigreplay.replay.analysis.analyze as mod

    real = mod.analyze

    def analyze(rec, tire, rig, opt=mod.DEFAULT_OPTIONS):
        if not _ON["value"]:
            return real(rec, tire, rig, opt)
        k = key(rec, tire, rig, opt)
        if k not in _MEMO:
            _MEMO[k] = real(rec, tire, rig, opt)
        got = _MEMO[k]
        return dataclasses.replace(got, recording=rec, events=list(got.events), notes=list(got.notes),
                                   warnings=list(rec.notes))

    analyze.__doc__ = real.__doc__
    for name, m in list(sys.modules.items()):
        if name.startswith("rigreplay") and m is not None:
            for attr, value in list(vars(m).items()):
                if value is real:
                    setattr(m, attr, analyze)
