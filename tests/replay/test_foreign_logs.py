"""The estimators on logs the project's simulator did not write: ``../shared/foreign_logs/``
(an independent simulator of the same physics, another rig's CAN layout and units; its truth
beside each log). Skipped with the reason where ../shared is absent.

The numbers come from that simulator's truth: the hub's rest, v*, the parameters."""
from __future__ import annotations

import sys
import tomllib

import numpy as np
import pytest

from ..conftest import ROOT

sys.path.insert(0, str(ROOT / "bench"))
import foreign  # noqa: E402

pytestmark = pytest.mark.slow  # (seconds each: the `slow` tier)

CASES = foreign.cases()
needs_corpus = pytest.mark.skipif(not CASES, reason="../shared/foreign_logs is not on this machine")
IDS = [c.name for c in CASES] or ["none"]
# the fit is seconds a log: the suite fits the logs that differ most (a short and a long lock,
# sensor noise, a slow ring channel, a stiff tire, a fast drum); bench/bench_fit.py fits every one
FIT_IDS = [n for n in IDS if n.split("_")[0] in ("f1", "f3", "f4", "f5", "f7")] or IDS


def _analysis(c):
    from rigreplay.decoders.recording import open_recording
    from rigreplay.models import load_rig, load_tire
    from rigreplay.replay.analysis.analyze import analyze

    rec = open_recording(c.log, dbc=c.dbc, channels=c.channels)
    return analyze(rec, load_tire(c.tire), load_rig(c.rig))


@pytest.fixture(scope="module")
def analyses():
    return {c.name: _analysis(c) for c in CASES}


@needs_corpus
@pytest.mark.parametrize("name", IDS)
def test_the_hub_at_rest_the_model_alongside_and_v_star(analyses, name, tmp_path):
    from rigreplay.replay.rerun_out.rrd_file import write_rrd

    c = next(x for x in CASES if x.name == name)
    a = analyses[name]
    assert len(a.events) == 1
    ea = a.events[0]
    s = ea.summary()
    # the lock is a transition: the hub's rest found within 20 ms of the simulator's release
    assert abs(s.t_rest_s - c.lock_time_s) < 0.02
    # the model alongside follows the measured ring speed (the target: <= 30 %)
    assert s.model_rms_error_ratio is not None and s.model_rms_error_ratio <= 0.30
    # v*: within max(0.25 m/s, 5 %) with the interval holding the truth where the test covers
    # it, else the status the truth calls for
    truth = c.v_star_mps
    if truth is not None and 1.2 <= truth <= 0.95 * s.v_rest_mps:
        assert s.v_star_measured_status == "measured", s.v_star_measured_note
        assert abs(s.v_star_measured_mps - truth) <= max(0.25, 0.05 * truth)
        lo, hi = s.v_star_measured_ci_mps
        assert lo <= truth <= hi
    elif truth is not None and truth > s.v_rest_mps:
        assert s.v_star_measured_status == "above" and s.v_star_measured_bound_mps <= truth
    else:
        ok = s.v_star_measured_mps is not None and abs(s.v_star_measured_mps - (truth or 0)) <= 0.25
        assert ok or s.v_star_measured_status in ("stable_above_floor", "not_observable")
    # and it exports
    write_rrd(a, tmp_path / "x.rrd")
    assert (tmp_path / "x.rrd").stat().st_size > 0


@needs_corpus
@pytest.mark.slow
@pytest.mark.parametrize("name", FIT_IDS)
def test_fit_recovers_the_parameters_from_a_tire_file_that_is_off(name, tmp_path):
    """From the true tire file put off (mu x1.15, C_T x1.8, K_T x1.3): mu within 2 %, C_T within
    15 %, K_T within 10 % (the issue's targets)."""
    import tomli_w

    from rigreplay.models import load_rig, load_tire
    from rigreplay.replay.fit import fit_logs

    c = next(x for x in CASES if x.name == name)
    doc = tomllib.loads(c.tire.read_text())
    doc.update(mu_s=doc["mu_s"] * 1.15, mu_c=doc["mu_c"] * 1.15, ct_nms_per_rad=doc["ct_nms_per_rad"] * 1.8,
               kt_nm_per_rad=doc["kt_nm_per_rad"] * 1.3)
    start = tmp_path / "start.toml"
    start.write_text(tomli_w.dumps(doc))
    res = fit_logs([c.log], load_tire(start), load_rig(c.rig), dbc=c.dbc, channels=c.channels)
    p = res.parameters
    got = {"mu_s": p["mu_s"].value, "mu_c": p["mu_c"].value, "ct": p["ct"].value,
           "kt": res.tire.kt_nm_per_rad}
    want = {"mu_s": c.params["mus"], "mu_c": c.params["muc"], "ct": c.params["CT"], "kt": c.params["KT"]}
    tol = {"mu_s": 0.02, "mu_c": 0.02, "ct": 0.15, "kt": 0.10}
    errs = {x: (got[x] - want[x]) / want[x] for x in tol}
    assert all(abs(errs[x]) <= tol[x] for x in tol), errs
    assert np.isfinite(p["ct"].sd) and p["ct"].state == "fitted"
