"""``batch --spec``: a lab's criteria per tire judged on each event (replay/spec.py; issue #38.5)."""
from __future__ import annotations

import polars as pl
import pytest

from rigreplay.replay.cli import main
from rigreplay.replay.errors import ReplayError
from rigreplay.replay.spec import FAIL, NOT_JUDGED, PASS, UNKNOWN, judge, load_spec

from ..conftest import SAMPLES


def _row(status="measured", v=4.7, ci=(4.58, 4.82), bound=None, tire="tire2", fz=2100.0, checks=None):
    from rigreplay.replay.batch_table import Row

    return Row(status=status, v_star_measured_mps=v, v_star_measured_ci_low_mps=ci[0] if ci else None,
               v_star_measured_ci_high_mps=ci[1] if ci else None, v_star_measured_bound_mps=bound,
               tire=tire, normal_load_n=fz, checks=checks, file="x.blf", event=0)


def _spec(tmp_path, text):
    f = tmp_path / "spec.toml"
    f.write_text(text)
    return load_spec(f)


@pytest.mark.parametrize("row, verdict", [
    (_row(ci=(4.58, 4.82)), PASS),  # the whole interval under 5
    (_row(v=5.2, ci=(5.05, 5.35)), FAIL),  # the whole interval over
    (_row(v=4.95, ci=(4.83, 5.07)), UNKNOWN),  # straddles: the data cannot tell
    (_row("stable_above_floor", None, None), PASS),
    (_row("below", None, None, bound=4.2), PASS),  # v* <= 4.2 <= 5
    (_row("below", None, None, bound=7.4), UNKNOWN),  # v* <= 7.4 says nothing against 5
    (_row("above", None, None, bound=9.3), FAIL),  # v* >= 9.3 > 5
    (_row("not_observable", None, None), UNKNOWN),
])
def test_v_star_at_most_judges_the_interval_not_the_value(tmp_path, row, verdict):
    spec = _spec(tmp_path, '[tire."*"]\nv_star_max_mps = 5.0\n')
    assert judge(spec, row)[0] == verdict


def test_a_tires_own_criteria_and_load_scope_and_the_model_check(tmp_path):
    spec = _spec(tmp_path, '[tire."*"]\nv_star_max_mps = 5.0\nmodel_agrees = true\n'
                           '[tire.tire1]\nv_star_max_mps = 3.0\nnormal_load_n = [2000, 2200]\n')
    assert judge(spec, _row(tire="tire1"))[0] == FAIL  # its own 3.0
    assert judge(spec, _row(tire="tire1", fz=2600.0))[0] == NOT_JUDGED  # outside its load range
    verdict, why = judge(spec, _row(checks="[model_disagrees] model 8.1 vs measured 4.7"))
    assert verdict == FAIL and "model_disagrees" in why
    assert judge(spec, _row("error", None, None))[0] == NOT_JUDGED


@pytest.mark.parametrize("text, said", [
    ('[tire."*"]\nv_star_max = 5\n', "unknown criterion"),
    ('[tire."*"]\nv_star_max_mps = "5"\n', "v_star_max_mps"),
    ('v_star_max_mps = 5\n', "[tire"),
    ('[tire."*"\n', "not a spec file"),
])
def test_a_spec_mistake_is_one_clear_error(tmp_path, text, said):
    with pytest.raises(ReplayError, match="spec.toml") as info:
        _spec(tmp_path, text)
    assert said in str(info.value)


def test_batch_with_a_spec_exits_3_naming_the_failing_events(tmp_path, capsys):
    spec = tmp_path / "spec.toml"
    spec.write_text('[tire.tire2]\nv_star_max_mps = 4.5\n[tire.tire1]\nstatuses = ["stable_above_floor", '
                    '"not_observable"]\n')
    logs = [str(SAMPLES / "tire2_v10.blf"), str(SAMPLES / "tire1_v10.asc")]
    out = tmp_path / "out"
    assert main(["batch", *logs, "-o", str(out), "--workers", "1", "--no-progress", "--tables-only",
                 "--spec", str(spec)]) == 3
    err = capsys.readouterr().err
    import re

    # the failing event named, with its v* and interval's end beside the limit it breaks
    assert "1 pass, 1 fail" in err and re.search(r"fail: \S*tire2_v10\.blf event 0 \(tire2\): v\* \d\.\d\d m/s "
                                                 r"\(from \d\.\d\d\) > 4\.5", err), err
    frame = pl.read_parquet(out / "summary.parquet")
    assert sorted(frame["spec"].to_list()) == ["fail", "pass"]
    assert "**Spec: FAIL**" in (out / "report.md").read_text()
    spec.write_text('[tire."*"]\nv_star_max_mps = 6.0\n')  # tire2 4.70 (to 4.82) passes, tire1 cannot be told
    assert main(["batch", *logs, "-o", str(out), "--workers", "1", "--no-progress", "--tables-only",
                 "--spec", str(spec)]) == 0
