"""A representative handful of the v* test matrix (bench/bench_vstar.py runs all of it): logs
written by ``rigreplay simulate`` (tire, rig and sensor variants), analyzed as a user would, and
checked against the simulator's truth sidecar (the model's frozen-speed v* at the log's load)."""
from __future__ import annotations

import functools
import sys

import pytest

from rigreplay.decoders.recording import open_recording
from rigreplay.replay.analysis.analyze import analyze, resolve_parameters

from ..conftest import ROOT, SAMPLES

sys.path.insert(0, str(ROOT / "bench"))
import vstar_matrix as vm  # noqa: E402

pytestmark = pytest.mark.slow  # (seconds each: the `slow` tier)


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    return tmp_path_factory.mktemp("vstar_matrix")


@functools.lru_cache(maxsize=None)  # (the coverage test reads the per-case tests' analyses again, in one process)
def _analyze(log):
    rec = open_recording(log)
    tire, rig = resolve_parameters(rec, None, None)
    (ea,) = analyze(rec, tire, rig).events
    return ea.v_star_measured, ea.event


def _within(measured, truth):
    return abs(measured - truth) <= max(0.25, 0.05 * truth)


MEASURED = [
    vm.case("kt5000", 10.0, 400.0, 1.0, 1000.0, "compliant", 50),  # v* 0.94 v_lock: 0.15 s after the lock
    vm.case("kt25000", 10.0, 400.0, 1.0, 1000.0, "compliant", 53),  # v* 1.7 m/s: 0.15 s before the floor
    vm.case("kt13000", 14.0, 250.0, 4.0, 2000.0, "compliant", 117),  # fast drum, 4x noise
    vm.case("kt8000", 10.0, 800.0, 1.0, 500.0, "compliant", 108),  # slow drum, 500 Hz ring sensor
    vm.case("kt25000", 14.0, 400.0, 4.0, 500.0, "rigid", 303),  # rigid rig: 3-state model, v* 11.4 m/s
]


@pytest.mark.parametrize("c", MEASURED, ids=lambda c: c.name)
def test_measured_v_star_within_target(c, folder):
    log = vm.make(c, folder)
    truth = vm.truth(log)["v_star_mps"]
    vs, _ = _analyze(log)
    assert vs.status == "measured", vs.reason
    assert _within(vs.v_star_mps, truth), (vs.v_star_mps, truth)


def test_the_95_percent_intervals_hold_the_truth_as_often_as_they_say(folder):
    """Coverage over the handful (a 95 % interval misses about one case in twenty, by design): at
    most one miss in the list, and no miss by more than the interval's own half-width."""
    missed = []
    for c in MEASURED:
        log = vm.make(c, folder)
        truth = vm.truth(log)["v_star_mps"]
        vs, _ = _analyze(log)
        lo, hi = vs.ci_mps
        if not lo <= truth <= hi:
            missed.append((c.name, truth, vs.ci_mps))
            assert min(abs(truth - lo), abs(truth - hi)) <= 0.5 * (hi - lo), (c.name, truth, vs.ci_mps)
    assert len(missed) <= 1, missed


def test_growth_from_the_lock_is_a_lower_bound(folder):
    log = vm.make(vm.case("kt5000", 10.0, 400.0, 1.0, 2000.0, "rigid", 300), folder)  # v* 11.3 m/s > v_lock
    vs, ev = _analyze(log)
    assert vs.status == "above" and vs.v_star_mps is None
    assert vs.bound_mps <= ev.v_lock_mps <= vm.truth(log)["v_star_mps"]


def test_a_mode_lost_in_the_noise_is_not_observable(folder):
    log = vm.make(vm.case("kt17000", 10.0, 800.0, 4.0, 500.0, "compliant", 121), folder)  # decays for 3 s
    vs, _ = _analyze(log)
    assert vs.status == "not_observable" and vs.v_star_mps is None and vs.amplitude_to_noise < 3


def test_tire1_is_stable_above_the_floor(folder):
    log = vm.make(vm.case("tire1", 10.0, 400.0, 1.0, 2000.0, "compliant", 201), folder)  # v* 0.61 m/s
    vs, _ = _analyze(log)
    assert vs.status == "stable_above_floor" and vs.v_star_mps is None


@pytest.mark.parametrize("name", ["tire_stiff_v10.blf", "tire_soft_v10.blf"])
def test_sample_logs_of_the_new_cases(name):
    vs, _ = _analyze(SAMPLES / name)
    truth = vm.truth(SAMPLES / name)["v_star_mps"]
    assert vs.status == "measured" and _within(vs.v_star_mps, truth)
    assert vs.ci_mps[0] <= truth <= vs.ci_mps[1]
