"""A long BLF read in its events' spans reads only the groups of containers that hold a frame in a
span (decoders/fast_can/blf_containers.py GroupIndex / GroupPlan, from the survey of pass 1): the
same events, statuses, v* and warnings as the whole read of the same file, from a fraction of its
groups; spans at the file's start and end; a cut file still says where it stops. Small simulated
logs with one container a group (so they have dozens of groups), not an hour-long one."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from rigreplay.decoders import spans as spans_module
from rigreplay.decoders.fast_can.blf_containers import GroupIndex, GroupStart
from rigreplay.replay.analysis import event_spans as pass1
from rigreplay.replay.logs import LogOptions, analyze_log, open_log

from ..conftest import SAMPLES
from .test_spans import same_events

pytestmark = pytest.mark.slow  # (seconds each: the `slow` tier)

ONE_CONTAINER = 1  # group bytes: every container its own group


@pytest.fixture
def small_groups(monkeypatch):
    """Pass 1 indexes (and pass 2 reads) groups of one container; counts the groups pass 2 reads."""
    monkeypatch.setattr(pass1, "SURVEY_GROUP_BYTES", ONE_CONTAINER)
    read = {}
    plan = GroupIndex.plan

    def counted(self, bounds_s):
        got = plan(self, bounds_s)
        read["groups"], read["of"] = (None if got is None else len(got.groups)), len(self.starts)
        return got
    monkeypatch.setattr(GroupIndex, "plan", counted)
    return read


@pytest.fixture(scope="module")
def multi(multi_event_blf):
    """Two events with 30 s at rest after each (~71 s, 50 containers)."""
    opt = LogOptions(read="whole")
    return multi_event_blf, open_log(multi_event_blf, opt).analysis()


def spans_read(path):
    opt = LogOptions(read="spans")
    return open_log(path, opt).analysis()


def test_only_the_groups_holding_the_spans_are_read_and_the_results_are_the_whole_reads(multi, small_groups):
    path, whole = multi
    got = spans_read(path)
    events = same_events(whole, got)
    assert len(events) == 2 and all(e.v_star_measured_status == "measured" for e in events)
    assert small_groups["groups"] < 0.5 * small_groups["of"] and small_groups["of"] >= 40
    assert got.summary().warnings == whole.summary().warnings  # the whole log's lost samples, from the survey
    rs, rw = got.recording, whole.recording
    assert rs.start_epoch_s == rw.start_epoch_s and rs.duration_s == rw.duration_s
    assert rs.dropped == spans_read_without_survey(path).dropped  # the survey's tallies: the same counts


def spans_read_without_survey(path):
    """Pass 2 as before the survey: the whole file read again, the tallies counted there."""
    spans, _ = pass1.event_spans(path)
    return spans_module.open_spans(path, spans)


@pytest.mark.parametrize("name", ["tire2_v10.blf", "tire2_truncated.blf"])
def test_a_span_at_the_files_start_or_end(name, small_groups):
    """tire2_v10 brakes 3 s in (its span starts before the first group); the truncated log ends
    mid-event (its span runs past the last group): the warnings say where it stops, as the whole read's."""
    opt = LogOptions(read="whole")
    whole = open_log(SAMPLES / name, opt).analysis()
    got = spans_read(SAMPLES / name)
    events = same_events(whole, got)
    assert got.summary().warnings == whole.summary().warnings
    if name == "tire2_truncated.blf":
        assert events[-1].t_stop_s is None
        assert any("keeping the" in w.message for w in got.summary().warnings)
    assert small_groups["groups"] is not None and small_groups["groups"] <= small_groups["of"]


def beside(path: Path, name: str, data: bytes) -> Path:
    """``data`` as ``name`` beside the log (its DBC found there), with the log's manifest copied."""
    import shutil

    out = path.with_name(name)
    shutil.copyfile(f"{path}.manifest.json", f"{out}.manifest.json")
    out.write_bytes(data)
    return out


def warnings_as_whole(log: Path) -> list[str]:
    """The span read's warnings, checked equal (with its events) to the whole read's."""
    opt = LogOptions(read="whole")
    whole = open_log(log, opt).analysis()
    got = spans_read(log)
    same_events(whole, got)
    said = [w.message for w in got.summary().warnings]
    assert said == [w.message for w in whole.summary().warnings]
    return said


def test_a_cut_long_blf_still_says_where_it_stops(multi, small_groups):
    path, _ = multi
    raw = path.read_bytes()
    said = warnings_as_whole(beside(path, "cut.blf", raw[:int(len(raw) * 0.8)]))  # in the second event's rest
    assert any("keeping the" in m and "breaks off at t =" in m for m in said)  # where it stopped
    assert small_groups["groups"] < small_groups["of"]


def index_of(first_last: list[tuple[float, float]]) -> GroupIndex:
    index = GroupIndex(1)
    for a, b in first_last:
        index.add(GroupStart(b"", 0, 0, False), np.array([a, b]) if np.isfinite(a) else np.array([np.nan]))
    index.complete = True
    return index


def test_the_plan_takes_every_group_with_a_frame_in_a_span():
    index = index_of([(0, 10), (10, 20), (np.nan, np.nan), (20, 30), (30, 40), (35, 50)])
    assert index.plan(np.array([-5.0, 0.5])).groups == (0,)  # a span from before the file
    assert index.plan(np.array([10.0, 20.0])).groups == (0, 1)  # [from, to): 10 is group 0's last frame
    assert index.plan(np.array([20.5, 21.0, 45.0, np.inf])).groups == (3, 5)  # to the end of the file
    assert index.plan(np.array([41.0, 42.0])).groups == (5,)  # out-of-order times: min and max
    assert index.plan(np.array([60.0, 61.0])).groups == ()
    index.complete = False
    assert index.plan(np.array([0.0, 1.0])) is None  # an index a read did not finish: read the whole file


@pytest.mark.slow
def test_events_analyzed_in_a_worker_process_are_the_callers(multi, monkeypatch):
    """A long log's events side by side (replay/analysis/event_workers.py): with two events and one
    worker, the worker takes the second; the results are those of the caller alone."""
    import dataclasses

    from rigreplay.replay.analysis import event_workers

    monkeypatch.setattr(event_workers, "MIN_EVENTS", 1)
    path, _ = multi
    opt = LogOptions(read="spans")
    rec = open_log(path, opt).recording()
    alone = analyze_log(rec, opt)
    beside = analyze_log(rec, dataclasses.replace(opt, analysis=dataclasses.replace(opt.analysis, event_workers=1)))
    for x, y in zip(same_events(alone, beside), beside.summary().events, strict=True):
        assert x == y
    assert [e.event for e in beside.events] == [e.event for e in alone.events]  # the rows as the caller found them


def test_a_damaged_container_between_the_events(multi, small_groups):
    """A container whose zlib data is broken, between the two events: the survey says so (as the
    whole read does), and the groups read after it check their frames' times as the whole read's."""
    from rigreplay.decoders.fast_can.blf_containers import FILE_HEADER, containers

    path, _ = multi
    raw = bytearray(path.read_bytes())
    bodies, _, _ = containers(bytes(raw), FILE_HEADER.unpack_from(raw)[1])
    _, body, end, _ = bodies[len(bodies) // 3]  # about 24 s in: the first event's rest
    mid = end - len(body) // 2
    raw[mid:mid + 64] = bytes(64)
    said = warnings_as_whole(beside(path, "damaged.blf", bytes(raw)))
    assert any("corrupt container" in m for m in said)


def test_another_format_is_read_whole_again_with_the_surveys_facts(tmp_path):
    """An ASC log has no group index: pass 2 reads it whole (as before the survey), the results the same."""
    from rigreplay.replay.cli import main

    out = tmp_path / "two.asc"
    assert main(["simulate", "--tire", str(SAMPLES / "tires/tire2.toml"), "--rig", str(SAMPLES / "rig.toml"),
                 "-o", str(out), "--rest-s", "5", "--v0-mps", "10", "--v0-mps", "9"]) == 0
    _, survey = pass1.event_spans(out)
    assert survey.index is None
    opt = LogOptions(read="whole")
    whole = open_log(out, opt).analysis()
    got = spans_read(out)
    same_events(whole, got)
    assert got.summary().warnings == whole.summary().warnings
